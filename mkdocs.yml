site_name: hybrid_grasp
site_description: >-
  Analysis, control and simulation of robot hands holding objects under hybrid active/passive
  closure
docs_dir: docs
exclude_docs: |
  /hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks/sphinx_roles.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # The package documents types in signatures, not in docstrings.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            members_order: source
            heading_level: 1
            show_root_heading: true
            show_root_full_path: true
            show_object_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Conventions: conventions.md
  - Hands, objects, contacts and the grasp state: grasp.md
  - The spaces of a grasp: closure.md
  - The controller and the internal forces: controller.md
  - The simulator: simulator.md
  - "Contact models: does the grasp really hold?": contact-models.md
  - "Quality measures: how good is a grasp?": quality.md
  - "Many grasps: batch analysis": batch.md
  - "The main job: reproducing Sec. VIII": main-job.md
  - Scenario files: scenario-files.md
  - Spatial hands and pictures: spatial-hands.md
  - Your own hand and object: own-hand.md
  - "Errors, warnings and complete results": errors.md
  - Notes on the paper: paper-notes.md
  - Benchmarks: benchmarks.md
  - Architecture and layout: architecture.md
  - API reference:
      - api/index.md
      - Model:
          - hybrid_grasp.hand: api/hand.md
          - hybrid_grasp.descriptions: api/descriptions.md
          - hybrid_grasp.urdf_checks: api/urdf_checks.md
          - hybrid_grasp.shapes: api/shapes.md
          - hybrid_grasp.rigid_object: api/rigid_object.md
          - hybrid_grasp.contacts: api/contacts.md
          - hybrid_grasp.contact_detection: api/contact_detection.md
          - hybrid_grasp.closing: api/closing.md
          - hybrid_grasp.grasp: api/grasp.md
          - hybrid_grasp.inverse_kinematics: api/inverse_kinematics.md
          - hybrid_grasp.problems: api/problems.md
      - Closure analysis:
          - hybrid_grasp.subspaces: api/subspaces.md
          - hybrid_grasp.closure: api/closure.md
      - Dynamics and control:
          - hybrid_grasp.dynamics: api/dynamics.md
          - hybrid_grasp.friction: api/friction.md
          - hybrid_grasp.internal_forces: api/internal_forces.md
          - hybrid_grasp.qp: api/qp.md
          - hybrid_grasp.conic: api/conic.md
          - hybrid_grasp.trajectory: api/trajectory.md
          - hybrid_grasp.controller: api/controller.md
          - hybrid_grasp.compiled_control: api/compiled_control.md
      - Simulation:
          - hybrid_grasp.simulation: api/simulation.md
          - hybrid_grasp.simulation.state: api/simulation.state.md
          - hybrid_grasp.simulation.controllers: api/simulation.controllers.md
          - hybrid_grasp.simulation.bilateral: api/simulation.bilateral.md
          - hybrid_grasp.simulation.bilateral_dynamics: api/simulation.bilateral_dynamics.md
          - hybrid_grasp.simulation.compiled: api/simulation.compiled.md
          - hybrid_grasp.simulation.frictional: api/simulation.frictional.md
          - hybrid_grasp.simulation.contact_states: api/simulation.contact_states.md
          - hybrid_grasp.simulation.mujoco_peer: api/simulation.mujoco_peer.md
          - hybrid_grasp.simulation.integrators: api/simulation.integrators.md
          - hybrid_grasp.simulation.simulator: api/simulation.simulator.md
          - hybrid_grasp.simulation.recorder: api/simulation.recorder.md
          - hybrid_grasp.simulation.results: api/simulation.results.md
          - hybrid_grasp.simulation.settings: api/simulation.settings.md
          - hybrid_grasp.holding: api/holding.md
          - hybrid_grasp.quality: api/quality.md
          - hybrid_grasp.batch: api/batch.md
          - hybrid_grasp.sampling: api/sampling.md
      - The main job and pictures:
          - hybrid_grasp.experiment: api/experiment.md
          - hybrid_grasp.timestep: api/timestep.md
          - hybrid_grasp.plots: api/plots.md
          - hybrid_grasp.visualization: api/visualization.md
      - Scenario files and the command line:
          - hybrid_grasp.scenario: api/scenario.md
          - hybrid_grasp.cli: api/cli.md
      - Utilities:
          - hybrid_grasp.spatial: api/spatial.md
          - hybrid_grasp.inertia: api/inertia.md
          - hybrid_grasp.validation: api/validation.md
          - hybrid_grasp.files: api/files.md
          - hybrid_grasp.progress: api/progress.md
          - hybrid_grasp.exceptions: api/exceptions.md
