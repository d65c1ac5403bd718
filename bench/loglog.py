"""A tiny log-log line plot written as PFM (no plotting library here);
turn it into PNG with `eclat convert plot.pfm plot.png`."""
import math, struct

def plot(path, series, guides, xr, yr, size=(520, 380)):
    """series: [(points [(x, y)], rgb)]; guides: [(slope, (x, y) it passes
    through, rgb, dashed)]; xr, yr: (lo, hi) decades of log10 x and y.
    Grid lines at every decade."""
    W, H = size
    img = [[(1.0, 1.0, 1.0) for _ in range(W)] for _ in range(H)]
    (x0, x1), (y0, y1) = xr, yr
    L, R, T, B = 40, 15, 15, 30
    def px(x, y):
        return (int(L + (x - x0) / (x1 - x0) * (W - L - R)), int(H - B - (y - y0) / (y1 - y0) * (H - T - B)))
    def put(x, y, c):
        if 0 <= x < W and 0 <= y < H:
            img[y][x] = c
    def line(a, b, c, th=1, dashed=False):
        (xa, ya), (xb, yb) = a, b
        n = max(abs(xb - xa), abs(yb - ya), 1)
        for k in range(n + 1):
            if dashed and (k // 6) % 2:
                continue
            x = round(xa + (xb - xa) * k / n); y = round(ya + (yb - ya) * k / n)
            if not (T <= y <= H - B):
                continue
            for dx in range(-th + 1, th):
                for dy in range(-th + 1, th):
                    put(x + dx, y + dy, c)
    def dot(p, c, r=3):
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                put(p[0] + dx, p[1] + dy, c)
    for d in range(math.ceil(x0), math.floor(x1) + 1):
        line(px(d, y0), px(d, y1), (0.85, 0.85, 0.85))
    for d in range(math.ceil(y0), math.floor(y1) + 1):
        line(px(x0, d), px(x1, d), (0.88, 0.88, 0.88))
    line(px(x0, y0), px(x1, y0), (0, 0, 0)); line(px(x0, y0), px(x0, y1), (0, 0, 0))
    for slope, (gx, gy), c, dashed in guides:
        lx, ly = math.log10(gx), math.log10(gy)
        line(px(x0, ly + slope * (x0 - lx)), px(x1, ly + slope * (x1 - lx)), c, 1 if not dashed else 2, dashed)
    for pts, c in series:
        p = [px(math.log10(x), math.log10(y)) for x, y in pts]
        for i in range(len(p) - 1):
            line(p[i], p[i + 1], c, 2)
        for q in p:
            dot(q, c)
    with open(path, 'wb') as f:
        f.write(b'PF\n%d %d\n-1.0\n' % (W, H))
        for y in range(H - 1, -1, -1):
            for x in range(W):
                f.write(struct.pack('<3f', *img[y][x]))

BLUE, RED, GREEN, GREY = (0.1, 0.3, 0.9), (0.85, 0.15, 0.1), (0.1, 0.6, 0.2), (0.45, 0.45, 0.45)
