"""The benchmark suite: every experiment of the paper as one config file (``conf/suite/experiment/``),
run by ``python reproduce.py`` in two tiers, written as one JSON per experiment and rendered into
the docs (docs/reproduce.md).

- :mod:`shepherd.suite.spec`: an experiment's config, checked;
- :mod:`shepherd.suite.stats`: interval estimates and the verdict against the paper;
- :mod:`shepherd.suite.runner`: one experiment's runs and its JSON;
- :mod:`shepherd.suite.render`: the report and the generated blocks of the Markdown docs.
"""
