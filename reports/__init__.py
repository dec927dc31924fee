"""Reports: the paper's reproduction, the demo, and the leaderboard pages with their plots.

Everything here runs episodes to draw or tabulate them (:mod:`.reproduce`, :mod:`.figures`,
:mod:`.demo`, :mod:`.leaderboard`); the evaluation it builds on is :mod:`dhc_bench.eval`.
"""
