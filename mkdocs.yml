site_name: catchmap
site_description: Robotic catching by a direct mapping from visual information to motor command
repo_url: https://github.com/catchmap/catchmap
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # The docstrings document several parameters on one line ("robot, learned:"),
            # which griffe reads as one unknown parameter.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            heading_level: 2
nav:
  - Home: index.md
  - Method:
      - The mapping, learned: method.md
      - Arm profiles: arms.md
  - The world:
      - Flights, vision, families: world.md
      - Data: data.md
  - Results:
      - Generated tables: results.md
      - Seeds and their roles: seeds.md
      - Catching, measured: catching.md
      - Rivals: rivals.md
      - Reports: reports.md
  - Safety: safety.md
  - Performance: performance.md
  - Campaigns on Ray: ray.md
  - Experiments and studies: experiments.md
  - Internals: internals.md
  - API: api.md
