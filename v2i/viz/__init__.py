"""Seeing a run: a headless renderer for every backend, animations, the run plot.

One renderer (:mod:`.render`), animations (:mod:`.animate`), the run plot
(:mod:`.plot_run`) and the gym environments' rendering (:mod:`.gym_render`).
Nothing here is imported by ``import v2i``; matplotlib, imageio and tqdm are
imported when used.
"""
