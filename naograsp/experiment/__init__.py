"""Trials and the papers' studies, on the simulator, with the campaign engine.

- the trial API: ``trial`` (``run_trial``: the world's set-up, then the method's context from
  ``trial_context`` -- reusable on a robot without ground truth --, scoring from ground truth in
  ``scoring``, the record assembled in ``trial_record``);
- configuration and its validation: ``config`` (TOML → ``TrialSettings``), ``method_sections``
  (the method sections' models, built from the ranges each method declares), ``preflight`` (outputs, workers, scheduler);
- the studies: ``studies`` (sweeps over cube positions, the gain comparison: specs, campaigns,
  summaries), ``compare_methods`` (several methods on the same cubes, paired statistics),
  ``reproduction`` (the reproduction's campaigns), ``table_plane_study``, ``scene_views``;
- their geometry: ``workspace`` (the camera's footprint and the sampled region), ``reach`` (the
  arm's kinematic reach); ``records`` reads a trials table.

Figures, tables and text from their data: ``naograsp.reports``; both together, as the commands
run them: ``naograsp.commands``.
"""
