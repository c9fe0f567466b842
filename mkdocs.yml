site_name: armada
site_description: Decentralized multi-arm motion planning, a fast C++ core with a thin Python layer
docs_dir: docs
site_dir: build/site
repo_url: https://example.invalid/armada
edit_uri: ""
nav:
  - Home: index.md
  - Guides:
      - Installing (portable wheel): guides/install.md
      - Python API tour: guides/python.md
      - Tasks: guides/tasks.md
      - Environment: guides/env.md
      - Expert (BiRRT): guides/expert.md
      - Planners and their spec: guides/planners.md
      - Training: guides/training.md
      - Evaluation: guides/evaluation.md
      - Cluster (Ray): guides/cluster.md
      - Collision model: guides/collision.md
      - Pick-and-place (Bullet): guides/pick_and_place.md
      - C++ API: guides/cpp.md
      - ONNX export: guides/onnx.md
      - 3D viewer: guides/viewer.md
      - Hardening: guides/hardening.md
  - API reference: api.md
  - Results:
      - Overview: results/README.md
      - Evaluation report: results/report.md
      - Planner studies: results/planners.md
      - Deadlocks and escaping: results/deadlocks.md
      - Tasks of other samplers: results/samplers.md
      - Workcells (16-64 arms): results/workcells.md
      - Pick-and-place: results/pick_and_place.md
      - Imitation study: results/training/imitation.md
      - SAC study: results/training/sac.md
      - Distilling the planner: results/training/distill.md
      - Table 2 ablations: results/training/table2.md
      - Training history: results/training-history.md
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
