site_name: shepherd
site_description: TorchRL + Hydra framework for multi-agent shepherding of stochastic, non-cohesive targets
docs_dir: docs
site_dir: outputs/site
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The model: model.md
      - Controllers: controllers.md
      - Baselines: baselines.md
      - Cohesive targets: cohesive.md
      - Scaling: scaling.md
      - Robotarium transfer: robotarium.md
  - Training:
      - Driving: driving.md
      - Selection: selection.md
      - Clusters: cluster.md
  - Benchmark suite: reproduce.md
  - Results: results.md
  - Performance: benchmarks.md
  - Extending: architecture.md
  - Reference:
      - Config keys: reference.md
      - Errors: errors.md
      - API: api.md
  - Notes:
      - Measurements: notes/measurements.md
      - Performance measurements: notes/performance.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
            heading_level: 2
