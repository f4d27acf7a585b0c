site_name: hnbf
site_description: Hybrid nonsmooth barrier functions for provably safe, composable robot control
repo_name: hnbf
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
nav:
  - Quick start: index.md
  - Concepts: concepts.md
  - Theory map: theory.md
  - Composing barriers: composing.md
  - Wrapping a controller: wrapping.md
  - Gymnasium: gymnasium.md
  - LIDAR on a real robot: lidar.md
  - Occupancy grids: occupancy_grid.md
  - Moving obstacles, higher order: moving_obstacles.md
  - Many robots: multi_robot.md
  - ROS node and bag replay: ros.md
  - IR-SIM: irsim.md
  - Scenarios: scenarios.md
  - Backends: backends.md
  - Benchmarks: benchmarks.md
  - Reliability: reliability.md
  - Campaigns: campaigns.md
  - Architecture: architecture.md
  - API reference: api.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
