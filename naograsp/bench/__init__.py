"""`naograsp bench`: what this machine does — physics step, render rate, blob, tracker and
control cost per step, the campaign engine's cost per trial, and each method's default trial in
simulated and wall time (``run.run_bench``; the JSON keys are its dict's). ``engine``: the null
trials of the engine's own cost (also ``bench/bench_engine.py``'s scale study); ``tracker``,
``trials``: the tracker's and the trials' figures."""
