site_name: torchsym
site_description: Discover the symmetries of an RL environment and build equivariant networks on them
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The two methods: discovery.md
      - Online discovery: online.md
      - Groups and representations: groups.md
      - Symmetry in learning: rl.md
      - Layout of the package: layout.md
  - How-to guides:
      - Your own environment: own-environment.md
      - An environment without a spec: infer-spec.md
      - Environments, specs and the dynamics check: environments.md
      - From a group to a network (and escnn): networks.md
      - Beyond one machine (Ray, large buffers): cluster.md
      - Command line: cli.md
  - Benchmarks: benchmarks.md
  - Limitations: limitations.md
  - API reference:
      - torchsym: reference/torchsym.md
      - torchsym.discovery: reference/discovery.md
      - torchsym.groups: reference/groups.md
      - torchsym.nn: reference/nn.md
      - torchsym.models: reference/models.md
      - torchsym.envs: reference/envs.md
      - torchsym.rl: reference/rl.md
      - Utilities: reference/utilities.md
