# Hydra's default job logging with the console on stderr: a train.py run's stdout is one line per
# validation (and the progress bar), its log records go to stderr and to <run dir>/train.log.
defaults:
  - default
  - _self_

handlers:
  console:
    stream: ext://sys.stderr
