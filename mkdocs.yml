site_name: crane_mjx
site_description: Residual RL for waste-container lifting with a truck-mounted loader crane, in JAX + MuJoCo MJX
docs_dir: docs
site_dir: build/site
theme:
  name: readthedocs
  navigation_depth: 3
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
hooks:
  - docs/hooks.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            docstring_style: google
            show_if_no_docstring: true
            heading_level: 2
nav:
  - Overview: index.md
  - The task and the physical model: task.md
  - Physical parameters: models/README.md
  - The nominal controller: controller.md
  - Training the residual policy: training.md
  - Evaluation and metrics: evaluation.md
  - Deploying a policy: deployment.md
  - Several devices: devices.md
  - Grids on a Ray cluster: grids.md
  - Rendered episodes: rendering.md
  - Performance: performance.md
  - Reliability: reliability.md
  - Developing: developing.md
  - Research log: research_log.md
  - API reference:
      - Overview: api/index.md
      - crane_mjx.sim: api/sim.md
      - crane_mjx.learn: api/learn.md
      - crane_mjx.study: api/study.md
      - crane_mjx.viz: api/viz.md
      - crane_mjx.cluster: api/cluster.md
      - crane_mjx (top level): api/top.md
exclude_docs: |
  hooks.py
