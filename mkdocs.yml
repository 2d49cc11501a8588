site_name: rippljax
site_description: A differentiable JAX simulator of AFM-tip-induced nano-ripples on polymers, with a fitting layer
docs_dir: docs
exclude_docs: |
  /hooks.py
  /raster_study.py
  /viscoplastic_study.py
  /raster_study.json
  /viscoplastic_study.json
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
      cache: false
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # the solvers are eqx.Module dataclasses whose fields are documented in the class docstring,
            # and many arguments are typed in prose ("(nm)") rather than by annotation
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - The model: model.md
  - Guide:
      - Command line: sections/cli.md
      - Python: sections/python.md
      - How the solver works: sections/solver.md
      - Gradients: sections/gradients.md
      - Accuracy: sections/accuracy.md
      - Speed: sections/speed.md
      - Sweeps, critical values, regimes: sections/sweeps.md
      - Fitting: sections/fitting.md
      - Viscoplastic rate: sections/viscoplastic.md
      - AFM data: sections/afm.md
      - Scan programs and raster images: sections/raster.md
      - Dynamic tip: sections/dynamic.md
      - Benchmarks: sections/benchmarks.md
      - Installation and dependencies: sections/install.md
      - Code layout: sections/layout.md
  - Notebooks:
      - notebooks/README.md
      - Reproduce the paper: notebooks/reproduce_paper.ipynb
      - Explore a scene: notebooks/explore.ipynb
      - Sensitivity: notebooks/sensitivity.ipynb
      - Fit the paper's data: notebooks/fit_ps_data.ipynb
      - Measure and fit: notebooks/measure_and_fit.ipynb
  - API reference:
      - rippljax: api/rippljax.md
      - fitting: api/fitting.md
  - Design notes: design-notes.md
