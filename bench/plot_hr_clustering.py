"""Log-log plot of initial linking against the number of input patches s
(README, docs/images/hr-clustering.png), from `bench/hr_scale.py`'s table:
links after the first refinement pass with clustering (blue) and without
(red). Guides: slope 1 (green) and slope 2 (grey dashed) through the first
points. Writes plot.pfm; then `eclat convert plot.pfm docs/images/hr-clustering.png`.
"""
import os, sys
sys.path.insert(0, os.path.dirname(__file__))
from loglog import plot, BLUE, RED, GREEN, GREY
clustered = [(187, 1536), (607, 5041), (1807, 15733), (6007, 55563), (18007, 172227), (60007, 666757)]
plain = [(187, 10446), (607, 97305), (1807, 820962)]
plot('plot.pfm', [(clustered, BLUE), (plain, RED)],
     [(1.0, clustered[0], GREEN, False), (2.0, plain[0], GREY, True)], (2.0, 5.0), (3.0, 8.0))
