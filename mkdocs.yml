site_name: graspscan
site_description: Every four-finger force-closure grasp of an object
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Overview: index.md
  - Usage: usage.md
  - Method: method.md
  - Point clouds: point-clouds.md
  - Contacts a finger can use: reachability.md
  - Ranking grasps: ranking.md
  - A real hand: hand.md
  - Does it hold?: simulate.md
  - Datasets: datasets.md
  - Big jobs: big-jobs.md
  - Promises: promises.md
  - Benchmarks: benchmarks.md
  - API: api.md
  - Contributing: CONTRIBUTING.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            members_order: source
