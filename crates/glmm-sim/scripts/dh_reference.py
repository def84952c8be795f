"""Reference forward kinematics of the Franka Panda from its modified-DH (Craig) table.

Independent of assets/panda.urdf: only the DH table of Franka's documentation is used.
T_i = RotX(alpha_i) @ TransX(a_i) @ RotZ(theta_i) @ TransZ(d_i); flange = TransZ(0.107);
hand = flange @ RotZ(-pi/4); TCP = hand @ TransZ(0.1034).
Run: python3 scripts/dh_reference.py   (numpy 2.x); paste the output into tests/fk_dh.rs.
"""
import numpy as np

DH = [  # a, d, alpha
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]
QMIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
QMAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def rotx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = [x, y, z]
    return t


def frames(q):
    """link1..link7, link8 (flange), hand, tcp: 10 world poses."""
    t = np.eye(4)
    out = []
    for (a, d, alpha), th in zip(DH, q):
        t = t @ rotx(alpha) @ trans(a, 0, 0) @ rotz(th) @ trans(0, 0, d)
        out.append(t)
    flange = t @ trans(0, 0, 0.107)
    hand = flange @ rotz(-np.pi / 4)
    tcp = hand @ trans(0, 0, 0.1034)
    return out + [flange, hand, tcp]


def fmt(v):
    t = "%.17g" % v
    return t if any(c in t for c in ".en") else t + ".0"


rng = np.random.default_rng(20261213)
qs = [np.array([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4])]
qs += [rng.uniform(QMIN, QMAX) for _ in range(7)]
print("const Q: [[f64; 7]; %d] = [" % len(qs))
for q in qs:
    print("    [" + ", ".join(fmt(v) for v in q) + "],")
print("];")
print("// positions of link1..link7, link8, hand, tcp for each q")
print("const P: [[[f64; 3]; 10]; %d] = [" % len(qs))
for q in qs:
    print("    [")
    for f in frames(q):
        print("        [" + ", ".join(fmt(v) for v in f[:3, 3]) + "],")
    print("    ],")
print("];")
print("// rotation matrix (row-major) of the TCP frame for each q")
print("const R_TCP: [[f64; 9]; %d] = [" % len(qs))
for q in qs:
    r = frames(q)[-1][:3, :3]
    print("    [" + ", ".join(fmt(v) for v in r.flatten()) + "],")
print("];")
