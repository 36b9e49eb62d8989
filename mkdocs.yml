# The documentation site: `make docs` builds it strictly (a warning, a broken link or a missing
# reference fails the build) into site/; CI builds it too.
site_name: ccgp_torch
site_description: Chance-constrained motion planning with GP models of distance-to-collision
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Tutorials:
      - Planar robot: tutorials/planar.md
      - Path budgets: tutorials/budgets.md
      - Dubins car: tutorials/car.md
      - Arm: tutorials/arm.md
      - Panda on MotionBenchMaker: tutorials/panda.md
  - Concepts: concepts.md
  - Stages, files and errors: stages.md
  - Config reference: config.md
  - API: api.md
  - Benchmarks: benchmarks.md
  - Experiments: experiments.md
  - Results: results.md
  - Development: development.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options: {warn_unknown_params: false, warn_missing_types: false}
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
