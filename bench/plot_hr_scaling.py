"""Log-log plot of hierarchical radiosity scaling (README, docs/images/hr-scaling.png).

The data rows are (leaves, links, solve seconds) printed by
`eclat radiosity --method hierarchical --bf-epsilon E --min-area 1e-7 --resolution 64x64 --spp 1`
for E = 0.3, 0.1, 0.03, 0.01, 0.008 (with the per-receiver error budget). Writes plot.pfm, then
`eclat convert plot.pfm docs/images/hr-scaling.png`.
x: log10 leaves; y: log10 of links (blue) and of solve time in ms (red);
green: slope 1 through the first links point; grey dashed: n^2, the element
pairs of classical radiosity.
"""
import os, sys
sys.path.insert(0, os.path.dirname(__file__))
from loglog import plot, BLUE, RED, GREEN, GREY
data = [(29931, 265368, 1.43), (55791, 492060, 2.44), (168705, 1571927, 11.15), (987543, 5626951, 28.47),
        (1591104, 9183420, 39.09)]
plot('plot.pfm',
     [([(a, b) for a, b, _ in data], BLUE), ([(a, t * 1000) for a, _, t in data], RED)],
     [(1.0, data[0][:2], GREEN, False), (2.0, (1e4, 1e8), GREY, True)],
     (4.0, 7.5), (0.0, 12.0))
