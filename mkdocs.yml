site_name: wingrock-jax
site_description: Batched, differentiable continuation of periodic orbits in JAX, applied to aircraft wing rock
repo_name: wingrock-jax
docs_dir: docs
strict: true
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  griffe_lists.py
  /notes-*.md
validation:  # strict turns each of these into an error
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false  # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    scheme: default
    primary: indigo

plugins:
  - search
  - mkdocs-jupyter:
      execute: false  # the notebooks are committed with their outputs; the tests check them
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_signature_annotations: false
            separate_signature: true
            heading_level: 4
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            extensions:
              - docs/griffe_lists.py:SeparateLists

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: [benchmarks/results]
      check_paths: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Reproducing the paper: tutorials/01_reproduce_paper.ipynb
      - Your own model: tutorials/02_your_own_model.ipynb
      - Tuning by gradient: tutorials/03_gradient_tuning.ipynb
  - How-to guides:
      - A detuning sweep on every core and across machines: how-to/sweep.md
      - Tuning omega by gradient, with your own objective: how-to/tuning.md
      - Your own vector field: how-to/own-field.md
      - Restarting from a saved branch or a special point: how-to/restart.md
      - Branch switching: how-to/branch-switching.md
      - Integrator resolution and phase condition: how-to/resolution-and-phase.md
      - The compilation cache: how-to/compilation-cache.md
  - Reference:
      - Commands and flags: reference/cli.md
      - Outputs, field by field: reference/outputs.md
      - Record schemas, CSV and progress: reference/schemas.md
      - Status values and stop reasons: reference/status.md
      - Failure behaviour: reference/failures.md
      - API: reference/api.md
      - The wing-rock models: model.md
  - Explanation:
      - Methods: explanation/methods.md
      - Validation against AUTO-07p and the paper: explanation/validation.md
      - Known limits: explanation/limits.md
      - Benchmark results: explanation/benchmarks.md
  - Development: development.md
