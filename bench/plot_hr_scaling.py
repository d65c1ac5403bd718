"""Log-log plot of hierarchical radiosity scaling (README, docs/images/hr-scaling.png).

The data rows are (leaves, links, solve seconds) printed by
`eclat radiosity --method hierarchical --bf-epsilon E --min-area 1e-7 --resolution 64x64 --spp 1`
for E = 0.3, 0.1, 0.03, 0.01, 0.008, 0.003. Plain Python (no plotting library
here): writes plot.pfm, then `eclat convert plot.pfm docs/images/hr-scaling.png`.
x: log10 leaves (grid at decades 10^4..10^7); y: log10 of links (blue) and of
solve time in ms (red), grid at decades 10^0..10^12; green: slope 1 through the
first links point; grey dashed: n^2, the element pairs of classical radiosity.
"""
import math, struct
W,H=520,380
img=[[(1.0,1.0,1.0) for _ in range(W)] for _ in range(H)]
data=[(28614,262753,1.13),(40995,449525,1.67),(141993,1349125,5.11),(932319,4747279,18.4),(1511427,8009430,29.0),(11591631,48600019,194.6)]
x0,x1=4.0,7.5
y0,y1=0.0,12.0
L,R,T,B=40,15,15,30
def px(x,y): return (int(L+(x-x0)/(x1-x0)*(W-L-R)), int(H-B-(y-y0)/(y1-y0)*(H-T-B)))
def put(x,y,c):
    if 0<=x<W and 0<=y<H: img[y][x]=c
def line(a,b,c,th=1):
    (xa,ya),(xb,yb)=a,b; n=max(abs(xb-xa),abs(yb-ya),1)
    for k in range(n+1):
        x=round(xa+(xb-xa)*k/n); y=round(ya+(yb-ya)*k/n)
        for dx in range(-th+1,th):
            for dy in range(-th+1,th): put(x+dx,y+dy,c)
def dot(p,c,r=3):
    for dx in range(-r,r+1):
        for dy in range(-r,r+1): put(p[0]+dx,p[1]+dy,c)
for d in range(4,8): line(px(d,y0),px(d,y1),(0.85,0.85,0.85))
for d in range(0,13): line(px(x0,d),px(x1,d),(0.88,0.88,0.88))
line(px(x0,y0),px(x1,y0),(0,0,0)); line(px(x0,y0),px(x0,y1),(0,0,0))
blue=(0.1,0.3,0.9); red=(0.85,0.15,0.1); grey=(0.45,0.45,0.45); green=(0.1,0.6,0.2)
pl=[px(math.log10(a),math.log10(b)) for a,b,t in data]
pt=[px(math.log10(a),math.log10(t*1000)) for a,b,t in data]
for i in range(len(data)-1): line(pl[i],pl[i+1],blue,2); line(pt[i],pt[i+1],red,2)
for p in pl: dot(p,blue)
for p in pt: dot(p,red)
for k in range(0,70,2):
    xa=x0+(x1-x0)*k/70; xb=x0+(x1-x0)*(k+1)/70
    if 2*xb<=y1: line(px(xa,2*xa),px(xb,2*xb),grey,2)
lx=math.log10(data[0][0]); ly=math.log10(data[0][1])
line(px(x0,ly-(lx-x0)),px(x1,ly+(x1-lx)),green,1)
with open('plot.pfm','wb') as f:
    f.write(b'PF\n%d %d\n-1.0\n'%(W,H))
    for y in range(H-1,-1,-1):
        for x in range(W): f.write(struct.pack('<3f',*img[y][x]))
