site_name: robopain
site_description: Learned robotic pain - MuJoCo benchmarks, self-supervised perturbation detection, collision anticipation and intrinsic-reward RL
repo_url: https://github.com/robopain/robopain
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - The study and its pipeline: pipeline.md
  - Envs:
      - Dodge Ball: envs.md
      - Rotating Bar and pain on an arm: rotating-bar.md
  - Cells and the sequence benchmark: cells.md
  - Perturbation detection: detection.md
  - Collision anticipation: anticipation.md
  - Intrinsic-reward RL: rl.md
  - Reliability: reliability.md
  - Performance: performance.md
  - API reference: api.md
  - Changelog: changelog.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
