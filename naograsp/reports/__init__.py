"""Campaign data → figures, tables and text; nothing here runs a trial.

- ``success_map``: the sweep's map (paper 000, Fig. 1(c)); ``plots``: error curves of a trial and
  paper 001's Fig. 5 and Fig. 1; ``table2``: paper 001's Table II files;
- ``comparison`` (+ ``comparison_plots``): the method comparison's compare.md / compare.json and
  figures; ``coasting``: how much of the servoing rested on confirmed poses;
- ``report``: ``build_report``, the reproduction's report.md and README_results.md, in sections:
  ``sweeps`` (with ``geography``), ``gains_section``, ``comparison``; ``sources`` reads a report
  directory;
- ``trial_outputs``: one trial's files; ``text``: number formats and markdown.

The numbers come from ``naograsp.experiment`` (studies, comparison) and ``naograsp.campaign.stats``;
the papers' from ``naograsp.paper_reference``.
"""
