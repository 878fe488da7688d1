"""reference_mission's own numbers stored, and the edges of its event logic.

Written from mutation testing (docs/mutation.md, sixth session, target ``numerics
--only reference.py``).  The numerics selection checks the solve_ivp reference only
against simulate, at 1e-6 (tests/_reference_check.py), so a change of its method or
tolerances, or of a switch (a frozen spin, a penetrator at rest, the speed's extrema)
that moves its numbers by less than that, passed every test.  Here:

- every output of :func:`reference_mission` is stored for 38 trajectories (each spin
  law and engine at the nominal row; a given I; no charge, 0.5 kg of it, a penetrator
  of 1 kg or 1.5 kg; an entry at V_opt, a V_opt of 1 m/s, a climb that leaves 1e-8 kg;
  the stalls, restarts, spin-downs and the peak above V_opt of
  tests/test_edge_regimes.py; and trajectories on the switches' edges: a start from
  rest, an entry at 0.5 m/s, a spin of 0.5 rad/s) at three tolerances: 1e-11 (its
  default), and 1e-6 and 1e-3, where the steps are long and a stop at an extremum or a
  switch moves the numbers far above rounding; four of them with RK45 too;
- :func:`_missed_crossing` on speeds written out, and the tolerance of its root search;
- :func:`_net_force_at_rest` against Eq. (1) written out, at spins under 1 rad/s;
- the guard of :func:`_segment`'s loop, and the extremum it looks for after a restart.

The stored numbers are this reference's own (scipy's DOP853); rel 1e-12 leaves room
for a platform's rounding, far below the 1e-6 of the accuracy contract.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from spart_uq import model
from spart_uq.numerics import reference
from spart_uq.numerics.reference import reference_mission

#: name -> (inputs over NOMINAL, V_opt [m/s], spin, engine, gravity)
V_NOM = 49.816729149069516          # simulate's V_opt of the nominal row
SCENARIOS = {
    **{f"nominal {s} {e}": ({}, V_NOM, s, e, True)
       for s in ("none", "constant", "routh", "dynamic") for e in ("matched", "constant_thrust")},
    # M_ch = 0: one coast, omega_end from the spin law at M0
    "no charge none": ({"M_ch": 0.0}, V_NOM, "none", "matched", True),
    "no charge constant": ({"M_ch": 0.0}, V_NOM, "constant", "matched", True),
    "no charge routh": ({"M_ch": 0.0}, V_NOM, "routh", "matched", True),
    "no charge dynamic": ({"M_ch": 0.0}, V_NOM, "dynamic", "matched", False),
    # half a kilogram of charge: a burn all the same
    "half a kilogram of charge": ({"M_ch": 0.5}, V_NOM, "constant", "matched", True),
    # an entry at V_opt itself: no coast to V_opt
    "entry at V_opt": ({"V_ent": 50.0}, 50.0, "constant", "matched", True),
    # a penetrator of 1 kg (0.5 kg of it charge): the mass is never a stop before M1
    **{f"one kilogram{c}": ({"M0": 1.0, "M_ch": m, "F0": 50.0, "B": 0.02, "R": 100.0}, 30.0,
                            "constant", "constant_thrust", True)
       for c, m in (("", 0.5), (", no charge", 0.0))},
    # M1 = 1 kg exactly: the last coast's mass is never a stop
    "one and a half kilograms": ({"M0": 1.5, "M_ch": 0.5, "F0": 50.0, "B": 0.02, "R": 100.0},
                                 30.0, "constant", "matched", True),
    # V_opt = 1 m/s: the matched burn's speed is never a stop
    "V_opt of 1 m/s": ({}, 1.0, "constant", "matched", True),
    # the climb to V_opt leaves 1e-8 kg of charge (it takes 44.28011081838531 kg): no
    # matched burn after it (the rule's margin is 1e-9 M0 = 5.3e-7 kg)
    "climb leaving 1e-8 kg": ({"V_ent": 10.0, "M_ch": 44.28011082838531}, 50.0, "constant",
                              "matched", True),
    # a given moment of inertia in place of a mu M
    "given I routh": ({"I": 0.3}, V_NOM, "routh", "matched", True),
    "given I dynamic": ({"I": 0.3, "k_rot": 0.2}, V_NOM, "dynamic", "constant_thrust", True),
    # tests/test_edge_regimes.py's rows (spin-down, stalls, restarts, a peak above V_opt)
    "spin down, alpha": (dict(F0=16511.574, B=7.3924632, mu0=0.16827610, a=0.27015303,
                              b=0.15846872, Delta=693.02912, omega0=383.82163, V_ent=7.5488902,
                              M0=542.99158, k_rot=0.10992080, alpha=0.023272201,
                              theta_deg=86.243784, R=68449.258, omega1=108.65746,
                              M_ch=251.06673), 47.26064581936633, "dynamic", "matched", False),
    "thrust spin down": (dict(F0=25474.191, B=10.082145, mu0=0.23960505, a=0.35592029,
                              b=0.21843641, Delta=667.48710, omega0=580.08610, V_ent=20.143415,
                              M0=493.39852, k_rot=0.037254455, alpha=0.0098961459,
                              theta_deg=89.136094, R=78870.823, omega1=159.41608,
                              M_ch=67.215822), 50.2659310074945, "dynamic", "constant_thrust",
                         True),
    "stall restart": (dict(F0=22406.586814186674, B=8.960575838149339, mu0=0.15121671997037933,
                           a=0.1982747736123336, b=0.2399169494805952, Delta=572.9200893221296,
                           omega0=352.9964675715034, V_ent=76.52673942200875,
                           M0=440.7680557014254, k_rot=0.2573013216116424,
                           alpha=0.021082514672623832, theta_deg=48.4886724702864,
                           R=37551.46234911252, omega1=120.86611669411651,
                           M_ch=131.39033571140018), 50.00574396475052, "dynamic",
                      "constant_thrust", False),
    "stall restart 2": (dict(F0=36086.523, B=6.3192672, mu0=0.22873011, a=0.28306492,
                             b=0.25026760, Delta=347.27617, omega0=540.21052, V_ent=144.40733,
                             M0=598.02735, k_rot=0.28093566, alpha=0.0, theta_deg=36.915236,
                             R=32477.576, omega1=59.953442, M_ch=389.77802), 75.56821431651372,
                        "dynamic", "constant_thrust", True),
    **{f"spin restart {e}": (dict(F0=16196.820733910645, B=15.32226592047617,
                                  mu0=0.17352255891473606, a=0.21037144890912254,
                                  b=0.29230195640804035, Delta=521.8740395971975,
                                  omega0=547.2882971367325, V_ent=405.42873193723557,
                                  M0=592.4419439379371, k_rot=0.1607273325621771, alpha=0.0,
                                  theta_deg=63.909921821158505, R=56134.203811755855,
                                  b1=0.11118347301449405, omega1=189.62805387100127,
                                  M_ch=333.7044697178871), 32.512726450453364, "dynamic", e,
                             True) for e in ("matched", "constant_thrust")},
    "thrust spin restart": (dict(F0=35681.082, B=15.337017, mu0=0.13227070, a=0.24879026,
                                 b=0.13904607, Delta=623.57758, omega0=480.93379,
                                 V_ent=488.99524, M0=368.87722, k_rot=0.18727592,
                                 alpha=0.027834817, theta_deg=34.709295, R=70962.127,
                                 b1=0.029794772, omega1=86.359802, M_ch=32.133310),
                            48.23347570167831, "dynamic", "constant_thrust", True),
    "thrust spin restart 2": (dict(F0=26454.356, B=14.561963, mu0=0.23161902, a=0.21786444,
                                   b=0.17930851, Delta=548.33085, omega0=7.1354842,
                                   V_ent=257.99562, M0=244.24933, k_rot=0.24779223, alpha=0.0,
                                   theta_deg=62.064422, R=43529.584, b1=0.0, omega1=75.865187,
                                   M_ch=89.234597), 42.622472103445844, "dynamic",
                              "constant_thrust", False),
    "peak above V_opt": (dict(F0=30371.459, B=10.211903, V_ent=14.458412, M0=550.63536,
                              mu0=0.11802155, Delta=658.06347, a=0.39116380, b=0.22734734,
                              omega0=213.42358, alpha=0.005, theta_deg=48.839261,
                              k_rot=0.014499708, R=71523.665, M_ch=254.77505),
                         54.53552359984263, "none", "matched", True),
    "long stall none": (dict(F0=20360.810, B=11.713538, mu0=0.15047928, a=0.25116271,
                             b=0.22108845, Delta=402.43230, omega0=37.704862, V_ent=494.96576,
                             M0=558.21731, k_rot=0.11460128, alpha=0.0097708653,
                             theta_deg=73.983985, R=31180.126, omega1=25.738397,
                             M_ch=217.62788), 41.69207210857472, "none", "constant_thrust",
                        False),
    **{f"long stall {s}": (dict(F0=38322.913, B=6.8337679, mu0=0.28398753, a=0.37293908,
                                b=0.25857289, Delta=643.18543, omega0=416.93610,
                                V_ent=260.77442, M0=538.33903, k_rot=0.27520479, alpha=0.0,
                                theta_deg=56.848960, R=32002.215, omega1=33.882818,
                                M_ch=371.46459), 74.88574321769546, s, "constant_thrust", False)
       for s in ("routh", "dynamic")},
    # from rest, a net force of +0.5 N at V = 0 (no gravity): the penetrator creeps
    "creep from rest": ({"V_ent": 0.0, "R": 27624.09131304847}, 50.0, "constant",
                        "constant_thrust", False),
    # entry at 0.5 m/s, thrust below the drag at rest: slows, stalls, rests
    "slow entry, weak thrust": ({"V_ent": 0.5, "R": 20000.0}, 50.0, "dynamic",
                                "constant_thrust", True),
    # entry at 0.5 m/s, accelerating at 0.09 m/s^2, then a peak as the weight falls
    "slow entry, slow rise": ({"V_ent": 0.5, "R": 22283.58}, 50.0, "constant",
                              "constant_thrust", True),
    # a spin of 0.5 rad/s at entry, spinning down
    "slow spin": ({"omega0": 0.5}, V_NOM, "dynamic", "matched", True),
    # no spin at entry; at V_opt the matched burn's net moment at omega = 0 is +0.5 N m
    "spin up at V_opt": ({"omega0": 0.0, "k_rot": 0.16267663610926633}, 50.0, "dynamic",
                         "matched", False),
}
RTOLS = (1e-11, 1e-6, 1e-3)
#: the trajectories also stored with solve_ivp's RK45 (at rtol 1e-6): the method reaches
#: each segment (the coasts, the climb, the burns, the coast of a charge-free row)
RK45 = ("nominal constant matched", "nominal dynamic constant_thrust", "peak above V_opt",
        "no charge constant")

GOLDEN = {
    ('nominal none matched', 1e-11): (
        88.70551079401243, 69.37792220689167, 45.67905293166001, 18.573781664824224,
        133.6307568033759, 0.9169420335681205, 0.0),
    ('nominal none matched', 1e-06): (
        88.70551033672523, 69.37792228533273, 45.67905293165981, 18.573781142186604,
        133.63075635917914, 0.9169420335681168, 0.0),
    ('nominal none matched', 0.001): (
        88.70579229867099, 69.37788593854518, 45.679052931659854, 18.574103692893217,
        133.63104256309825, 0.9169420335681172, 0.0),
    ('nominal none constant_thrust', 1e-11): (
        88.70551079401243, 69.37792220689167, 46.19187312741752, 18.120502255121323,
        133.69029758943051, 0.9375745526838967, 0.0),
    ('nominal none constant_thrust', 1e-06): (
        88.70551033672523, 69.37792228533273, 46.19187232749705, 18.12050251207458,
        133.69029712490436, 0.9375745526838967, 0.0),
    ('nominal none constant_thrust', 0.001): (
        88.70579229867099, 69.37788593854518, 46.191873011873895, 18.120815355892773,
        133.69057430631185, 0.9375745526838967, 0.0),
    ('nominal constant matched', 1e-11): (
        93.71272331593, 73.59361632670168, 47.71048743645663, 19.33026152613931,
        140.63436528929762, 0.9577201926222376, 350.0),
    ('nominal constant matched', 1e-06): (
        93.71272287143444, 73.59361652618928, 47.71048743645683, 19.330260851948765,
        140.63436481459487, 0.9577201926222412, 350.0),
    ('nominal constant matched', 0.001): (
        93.7130021856347, 73.5935503811908, 47.71048743645645, 19.330601751553587,
        140.63463956920083, 0.9577201926222337, 350.0),
    ('nominal constant constant_thrust', 1e-11): (
        93.71272331593, 73.59361632670168, 47.21709109272177, 19.760470866267426,
        140.57117828569088, 0.9375745526838966, 350.0),
    ('nominal constant constant_thrust', 1e-06): (
        93.71272287143444, 73.59361652618928, 47.217091602283375, 19.760469640050943,
        140.5711777685236, 0.9375745526838968, 350.0),
    ('nominal constant constant_thrust', 0.001): (
        93.7130021856347, 73.5935503811908, 47.217091174817796, 19.760798537982737,
        140.57144009399133, 0.9375745526838967, 350.0),
    ('nominal routh matched', 1e-11): (
        94.41161014859541, 74.65706616377344, 47.230665396391885, 18.982185829282685,
        140.869917389448, 0.9480884474583, 0.0),
    ('nominal routh matched', 1e-06): (
        94.4116092895003, 74.65706633711348, 47.23066539639184, 18.98218458738097,
        140.8699163208863, 0.9480884474582991, 0.0),
    ('nominal routh matched', 0.001): (
        94.4118624195374, 74.6569901999325, 47.23066539639184, 18.982466857451314,
        140.87012245377565, 0.9480884474582985, 0.0),
    ('nominal routh constant_thrust', 1e-11): (
        94.41161014859541, 74.65706616377344, 46.98195242863487, 19.2029954727429,
        140.8420140651512, 0.9375745526838968, 0.0),
    ('nominal routh constant_thrust', 1e-06): (
        94.4116092895003, 74.65706633711348, 46.98195276630854, 19.202994016218014,
        140.84201311964003, 0.9375745526838968, 0.0),
    ('nominal routh constant_thrust', 0.001): (
        94.4118624195374, 74.6569901999325, 46.98195248030814, 19.203296743391064,
        140.8422394236317, 0.9375745526838968, 0.0),
    ('nominal dynamic matched', 1e-11): (
        91.69685775204792, 72.15611563955143, 46.45363025231201, 18.777685521636215,
        137.38743141349966, 0.9324905718580224, 0.0),
    ('nominal dynamic matched', 1e-06): (
        91.69685548585961, 72.15611404426504, 46.45363025231221, 18.777684769478213,
        137.38742906605546, 0.9324905718580266, 0.0),
    ('nominal dynamic matched', 0.001): (
        91.69719475941633, 72.15611419562568, 46.45363025231204, 18.778001095527713,
        137.38774554346543, 0.9324905718580229, 0.0),
    ('nominal dynamic constant_thrust', 1e-11): (
        91.69685775204792, 72.15611563955143, 46.58837652343584, 18.65577952589784,
        137.4002716888851, 0.9375745526838967, 0.0),
    ('nominal dynamic constant_thrust', 1e-06): (
        91.69685548585961, 72.15611404426504, 46.588376469859796, 18.655778780344292,
        137.40026929446913, 0.9375745526838967, 0.0),
    ('nominal dynamic constant_thrust', 0.001): (
        91.69719475941633, 72.15611419562568, 46.588376515553406, 18.656088113561452,
        137.40057882474053, 0.9375745526838967, 0.0),
    ('no charge none', 1e-11): (
        88.70551079387755, 88.70551079387755, 0.0, 0.0, 88.70551079387755, 0.0, 0.0),
    ('no charge none', 1e-06): (
        88.7055095963979, 88.7055095963979, 0.0, 0.0, 88.7055095963979, 0.0, 0.0),
    ('no charge none', 0.001): (
        88.70520696662683, 88.70520696662683, 0.0, 0.0, 88.70520696662683, 0.0, 0.0),
    ('no charge constant', 1e-11): (
        93.71272331587215, 93.71272331587215, 0.0, 0.0, 93.71272331587215, 0.0, 350.0),
    ('no charge constant', 1e-06): (
        93.71272165365366, 93.71272165365366, 0.0, 0.0, 93.71272165365366, 0.0, 350.0),
    ('no charge constant', 0.001): (
        93.71260058495751, 93.71260058495751, 0.0, 0.0, 93.71260058495751, 0.0, 350.0),
    ('no charge routh', 1e-11): (
        94.41161014862706, 94.41161014862706, 0.0, 0.0, 94.41161014862706, 0.0, 0.0),
    ('no charge routh', 1e-06): (
        94.41160867022452, 94.41160867022452, 0.0, 0.0, 94.41160867022452, 0.0, 0.0),
    ('no charge routh', 0.001): (
        94.41154290711779, 94.41154290711779, 0.0, 0.0, 94.41154290711779, 0.0, 0.0),
    ('no charge dynamic', 1e-11): (
        86.59015527905952, 86.59015527905952, 0.0, 0.0, 86.59015527905952, 0.0, 0.0),
    ('no charge dynamic', 1e-06): (
        86.59015504407614, 86.59015504407614, 0.0, 0.0, 86.59015504407614, 0.0, 0.0),
    ('no charge dynamic', 0.001): (
        86.59031576241931, 86.59031576241931, 0.0, 0.0, 86.59031576241931, 0.0, 0.0),
    ('half a kilogram of charge', 1e-11): (
        93.71272331593, 73.59361632670168, 1.327675761487484, 20.097073161919894,
        95.01836525010906, 0.02665120300280266, 350.0),
    ('half a kilogram of charge', 1e-06): (
        93.71272287143444, 73.59361652618928, 1.3276757614873986, 20.097072517723333,
        95.01836480540001, 0.026651203002800994, 350.0),
    ('half a kilogram of charge', 0.001): (
        93.7130021856347, 73.5935503811908, 1.3276757614873276, 20.097418531029263,
        95.01864467370739, 0.02665120300279955, 350.0),
    ('entry at V_opt', 1e-11): (
        20.22115720402341, 0.0, 47.693608338231506, 19.428502269429494, 67.122110607661,
        0.95387216676463, 350.0),
    ('entry at V_opt', 1e-06): (
        20.221158148095817, 0.0, 47.69360833823178, 19.4285016647043, 67.12211000293608,
        0.9538721667646355, 350.0),
    ('entry at V_opt', 0.001): (
        20.221160089640158, 0.0, 47.69360833823178, 19.42881767008913, 67.12242600832091,
        0.9538721667646355, 350.0),
    ('one kilogram', 1e-11): (
        97.4840861466315, 87.8707164808975, 696.7989991887736, 10.500718596338515,
        795.1704342660096, 13.1, 350.0),
    ('one kilogram', 1e-06): (
        97.48408672825657, 87.8707175085429, 696.798991545583, 10.500726891730437,
        795.1704359458563, 13.1, 350.0),
    ('one kilogram', 0.001): (
        97.48364337892951, 87.8706933162249, 696.7986674953681, 10.500711201982313,
        795.1700720135753, 13.1, 350.0),
    ('one kilogram, no charge', 1e-11): (
        97.48408614673336, 97.48408614673336, 0.0, 0.0, 97.48408614673336, 0.0, 350.0),
    ('one kilogram, no charge', 1e-06): (
        97.48408435209647, 97.48408435209647, 0.0, 0.0, 97.48408435209647, 0.0, 350.0),
    ('one kilogram, no charge', 0.001): (
        97.48362701991876, 97.48362701991876, 0.0, 0.0, 97.48362701991876, 0.0, 350.0),
    ('one and a half kilograms', 1e-11): (
        151.45459037368744, 135.32314229024493, 713.9700645255762, 9.613369665736855,
        858.906576481558, 23.79900215085254, 350.0),
    ('one and a half kilograms', 1e-06): (
        151.4545882459634, 135.32314211200446, 713.9700632508557, 9.613369180028826,
        858.906574542889, 23.799002108361858, 350.0),
    ('one and a half kilograms', 0.001): (
        151.45347177689982, 135.3230681956257, 713.9700645254854, 9.612944749628696,
        858.9060774707398, 23.799002150849528, 350.0),
    ('V_opt of 1 m/s', 1e-11): (
        93.71272331584939, 93.70036619799347, 2.1122028474331955, 0.01184283879310044,
        95.82441188421977, 2.1122028474332044, 350.0),
    ('V_opt of 1 m/s', 1e-06): (
        93.71272213538501, 93.70036501752254, 2.1122028474331955, 0.011842838798756361,
        95.8244107037545, 2.112202847433207, 350.0),
    ('V_opt of 1 m/s', 0.001): (
        93.71270293197678, 93.70034581411431, 2.1122028474331955, 0.011842838798770572,
        95.82439150034628, 2.112202847433202, 350.0),
    ('climb leaving 1e-8 kg', 1e-11): (
        1.2085429992363734, 0.0, 91.78000662168559, 18.28719166654531, 110.0671982882309,
        2.306439171852274, 350.0),
    ('climb leaving 1e-8 kg', 1e-06): (
        1.20854268489971, 0.0, 91.78002435011734, 18.287171424449397, 110.06719577456674,
        2.3064391723731563, 350.0),
    ('climb leaving 1e-8 kg', 0.001): (
        1.2082506094852983, 0.0, 91.78143248092277, 18.28607717945161, 110.06750966037438,
        2.306439172373153, 350.0),
    ('given I routh', 1e-11): (
        108.89459654799988, 88.05126143160487, 51.1086965883062, 19.98081355675467,
        159.14077157666574, 1.025934409209619, 0.0),
    ('given I routh', 1e-06): (
        108.89459597736528, 88.05126093650306, 51.108696588306046, 19.980813663749217,
        159.14077118855832, 1.0259344092096163, 0.0),
    ('given I routh', 0.001): (
        108.89441667985211, 88.05120195924319, 51.10869658830582, 19.980630784420157,
        159.14052933196916, 1.0259344092096114, 0.0),
    ('given I dynamic', 1e-11): (
        91.5769359289085, 72.03619381641197, 42.393246089884045, 15.033445378502563,
        129.46288528479857, 0.9375745526838967, 0.0),
    ('given I dynamic', 1e-06): (
        91.57693483366371, 72.03619339192052, 42.393245954216354, 15.03344747046377,
        129.46288681660064, 0.9375745526838968, 0.0),
    ('given I dynamic', 0.001): (
        91.57771936014396, 72.03663883221209, 42.39324470688139, 15.033005001430695,
        129.46288854052418, 0.9375745526838966, 0.0),
    ('spin down, alpha', 1e-11): (
        0.9373995952525986, 0.0, 430.49150223565056, 6.886824596085546, 437.3783268317361,
        9.340276806050625, 0.0),
    ('spin down, alpha', 1e-06): (
        0.9373995951825759, 0.0, 430.49152210360097, 6.8868245257827425, 437.3783466293837,
        9.34027725162219, 0.0),
    ('spin down, alpha', 0.001): (
        0.9373995951825772, 0.0, 430.482956082319, 6.886749666570097, 437.3697057488891,
        9.339847153041667, 0.0),
    ('thrust spin down', 1e-11): (
        4.663624210139223, 0.0, 118.41549651466066, 9.007874378039801, 127.42337089270046,
        2.2328339801906214, 0.0),
    ('thrust spin down', 1e-06): (
        4.663627408316873, 0.0, 118.4154923770042, 9.00787529847831, 127.42336767548251,
        2.2328339801906214, 0.0),
    ('thrust spin down', 0.001): (
        4.663625752928056, 0.0, 118.41462175517488, 9.007879994835449, 127.42250175001033,
        2.2328339801906214, 0.0),
    ('stall restart', 1e-11): (
        25.034098011960484, 11.835372851230854, 36.442483704323706, 0.021137154880385367,
        48.29899371043494, 9.167224337722876, 4428.421000444956),
    ('stall restart', 1e-06): (
        25.034097163937627, 11.835372886135275, 36.442480919234626, 0.021137189079468044,
        48.29899099444937, 9.167224337722876, 4428.4210120391535),
    ('stall restart', 0.001): (
        25.033156065768154, 11.835366846862318, 36.442455064643795, 0.02113778380679321,
        48.2989596953129, 9.167224337722876, 4428.422427466152),
    ('stall restart 2', 1e-11): (
        84.14342095169562, 46.5566125891508, 227.43936058768554, 5.712626825185453,
        279.7086000020218, 31.443800251595132, 4069.792690006374),
    ('stall restart 2', 1e-06): (
        84.14342005276156, 46.556612510496194, 227.4393359175377, 5.712627374958856,
        279.70857580299275, 31.443800251595132, 4069.7925632682695),
    ('stall restart 2', 0.001): (
        84.14345025731743, 46.556293620996215, 227.4222170721892, 5.711645960484702,
        279.6901566536701, 31.443800251595132, 4069.6953751381334),
    ('spin restart matched', 1e-11): (
        115.10933916469295, 96.43469357081032, 888.3586187945499, 6.9506829196388935,
        991.7439952849991, 27.323411961415562, 0.0),
    ('spin restart matched', 1e-06): (
        115.1093373561241, 96.4346932727341, 888.358624378462, 6.950684801525313,
        991.7440024527214, 27.323412133161, 0.0),
    ('spin restart matched', 0.001): (
        115.10915495263458, 96.43477266174602, 888.3589277344662, 6.950212983990923,
        991.7439133802031, 27.323421463538253, 0.0),
    ('spin restart constant_thrust', 1e-11): (
        115.10933916469295, 96.43469357081032, 780.7791489940422, 12.735833072501123,
        889.9496756373536, 15.575275879797255, 351.0035466522655),
    ('spin restart constant_thrust', 1e-06): (
        115.1093373561241, 96.4346932727341, 780.779148113625, 12.735832652050135,
        889.9496740384092, 15.575275879797257, 351.0035462547719),
    ('spin restart constant_thrust', 0.001): (
        115.10915495263458, 96.43477266174602, 780.7795760010529, 12.73520549053967,
        889.9495541533386, 15.575275879797253, 351.0039318116058),
    ('thrust spin restart', 1e-11): (
        41.330410700183386, 36.12387776926361, 21.261876251712536, 0.08599537114584166,
        57.471749392121986, 1.1863972482110072, 401.0891807269256),
    ('thrust spin restart', 1e-06): (
        41.3304100829858, 36.1238776900438, 21.261876289591527, 0.0859953693656692,
        57.471749349000994, 1.1863972482110072, 401.08917995014093),
    ('thrust spin restart', 0.001): (
        41.330354219816904, 36.12385613960397, 21.2618828738078, 0.08599553131171689,
        57.47173454472349, 1.1863972482110072, 401.089162968957),
    ('thrust spin restart 2', 1e-11): (
        31.28541703276746, 25.424762285844903, 133.27749635428245, 1.9979068990222117,
        160.70016553914957, 5.370936789563621, 1718.9134961966688),
    ('thrust spin restart 2', 1e-06): (
        31.285416855424142, 25.42476225024024, 133.27749695512054, 1.9979066742644989,
        160.70016587962527, 5.370936789563622, 1718.9134961159184),
    ('thrust spin restart 2', 0.001): (
        31.285373699946806, 25.424774728238837, 133.27743129824478, 1.997947461738022,
        160.70015348822164, 5.370936789563621, 1718.9134858726243),
    ('peak above V_opt', 1e-11): (
        2.091185304798752, 0.0, 379.4070056898107, 5.577976709879749, 384.98498239969047,
        7.21219937519455, 0.0),
    ('peak above V_opt', 1e-06): (
        2.091184592424324, 0.0, 379.407060302658, 5.577976109400311, 384.9850364120583,
        7.212200356943289, 0.0),
    ('peak above V_opt', 0.001): (
        2.091140749187595, 0.0, 379.408414278034, 5.577952024996932, 384.98636630303093,
        7.212175947437592, 0.0),
    ('long stall none', 1e-11): (
        88.70120463630849, 78.09419239851357, 29.284971914302332, 0.0, 107.3791643128159,
        18.28681018158811, 0.0),
    ('long stall none', 1e-06): (
        88.7012055935108, 78.0941925167679, 29.28497075083756, 0.0, 107.37916326760546,
        18.28681018158811, 0.0),
    ('long stall none', 0.001): (
        88.70085777681165, 78.0940888701721, 29.285012124007707, 0.0, 107.37910099417981,
        18.28681018158811, 0.0),
    ('long stall routh', 1e-11): (
        109.74893847438184, 81.50700344359423, 51.95096303248029, 0.0, 133.45796647607452,
        30.41155825620195, 0.0),
    ('long stall routh', 1e-06): (
        109.74893977452733, 81.5070032961298, 51.95096122201454, 0.0, 133.45796451814434,
        30.41155825620195, 0.0),
    ('long stall routh', 0.001): (
        109.74843099273727, 81.5069587084996, 51.95076309138331, 0.0, 133.4577217998829,
        30.411558256201953, 0.0),
    ('long stall dynamic', 1e-11): (
        106.83313984537637, 79.06127774679852, 50.52928026128579, 0.0, 129.59055800808432,
        30.411558256201953, 0.0),
    ('long stall dynamic', 1e-06): (
        106.83313886382766, 79.0612764984391, 50.529277776165344, 0.0, 129.59055427460444,
        30.411558256201953, 0.0),
    ('long stall dynamic', 0.001): (
        106.83323393378161, 79.06155023722602, 50.52915170677309, 0.0, 129.5907019439991,
        30.411558256201953, 0.0),
    ('creep from rest', 1e-11): (
        0.0, 0.0, 0.0013940484646916248, 2.614161249796243e-08, 0.0013940746063041227,
        1.707205477478406, 350.0),
    ('creep from rest', 1e-06): (
        0.0, 0.0, 0.0013940484647575672, 2.6141612500998196e-08, 0.0013940746063700682,
        1.707205477478406, 350.0),
    ('creep from rest', 0.001): (
        0.0, 0.0, 0.0013940484647748603, 2.6141612501215036e-08, 0.0013940746063873615,
        1.707205477478406, 350.0),
    ('slow entry, weak thrust', 1e-11): (
        0.0030892419584991285, 0.0, 0.030491753484412958, 0.0, 0.030491753484412958, 2.358, 0.0),
    ('slow entry, weak thrust', 1e-06): (
        0.0030892419584995345, 0.0, 0.030491752431800693, 0.0, 0.030491752431800693, 2.358, 0.0),
    ('slow entry, weak thrust', 0.001): (
        0.0030892419584995345, 0.0, 0.03049175348449165, 0.0, 0.03049175348449165, 2.358, 0.0),
    ('slow entry, slow rise', 1e-11): (
        0.0030895001449550417, 0.0, 1.01895553806692, 0.001396744922909976, 1.02035228298983,
        2.116356527990565, 350.0),
    ('slow entry, slow rise', 1e-06): (
        0.0030895001449554194, 0.0, 1.018955538074707, 0.0013967449229230766, 1.0203522829976301,
        2.116356527990565, 350.0),
    ('slow entry, slow rise', 0.001): (
        0.0030895001449554194, 0.0, 1.0189555377913488, 0.0013967449233869278, 1.0203522827147358,
        2.116356527990565, 350.0),
    ('slow spin', 1e-11): (
        91.55612385272599, 72.0153817402295, 46.453630252311925, 18.777685521636243,
        137.24669751417767, 0.9324905718580211, 0.0),
    ('slow spin', 1e-06): (
        91.55612330330048, 72.01538186153151, 46.45363025231201, 18.77768476955856,
        137.24669688340208, 0.9324905718580228, 0.0),
    ('slow spin', 0.001): (
        91.55639858956707, 72.01531806805389, 46.45363025231191, 18.77800109407562,
        137.24694941444142, 0.9324905718580204, 0.0),
    ('spin up at V_opt', 1e-11): (
        86.45035750964105, 69.53734442886147, 36.29822278830491, 16.34184206477731,
        122.1774092819437, 0.7259644557660982, 0.0),
    ('spin up at V_opt', 1e-06): (
        86.45035742533038, 69.53734418431586, 36.29822278830491, 16.34184238792865,
        122.17740936054942, 0.7259644557660974, 0.0),
    ('spin up at V_opt', 0.001): (
        86.45014136674064, 69.53726354598987, 36.29822278830514, 16.341657912510982,
        122.177144246806, 0.7259644557661028, 0.0),
}
GOLDEN_RK45 = {
    'nominal constant matched': (
        93.71280877101161, 73.59367912041287, 47.710487435886776, 19.330295313748323,
        140.63446187004797, 0.9577201926107971, 350.0),
    'nominal dynamic constant_thrust': (
        91.69678606529723, 72.15602187042388, 46.588371266980886, 18.655817971315955,
        137.40021110872073, 0.9375745526838966, 0.0),
    'peak above V_opt': (
        2.091185037708712, 0.0, 379.4055743806806, 5.577994298261331, 384.98356867894194,
        7.212172886410658, 0.0),
    'no charge constant': (
        93.71280361070761, 93.71280361070761, 0.0, 0.0, 93.71280361070761, 0.0, 350.0),
}


KEYS = ("L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps", "omega_end")


@pytest.mark.parametrize("name, rtol", list(GOLDEN), ids=[f"{n}-{r:g}" for n, r in GOLDEN])
def test_reference_mission_gives_its_stored_numbers(name, rtol):
    inputs, V_opt, spin, engine, gravity = SCENARIOS[name]
    got = reference_mission(inputs, V_opt=V_opt, spin=spin, engine=engine, gravity=gravity,
                            rtol=rtol)
    # abs=0: a stored 0.0 (no coast to V_opt, a spin stopped) is exactly 0
    assert [float(got[k]) for k in KEYS] == pytest.approx(GOLDEN[name, rtol], rel=1e-12, abs=0)


@pytest.mark.parametrize("name", list(GOLDEN_RK45))
def test_the_method_reaches_every_segment(name):
    inputs, V_opt, spin, engine, gravity = SCENARIOS[name]
    got = reference_mission(inputs, V_opt=V_opt, spin=spin, engine=engine, gravity=gravity,
                            rtol=1e-6, method="RK45")
    assert [float(got[k]) for k in KEYS] == pytest.approx(GOLDEN_RK45[name], rel=1e-12, abs=0)


def test_the_defaults_are_constant_spin_and_the_matched_engine():
    # every other call names them
    got = reference_mission({}, V_opt=V_NOM)
    assert ([float(got[k]) for k in KEYS]
            == pytest.approx(GOLDEN["nominal constant matched", 1e-11], rel=1e-12, abs=0))


class _Step:
    """solve_ivp's solution as _missed_crossing reads it: the step ends ``t`` and a
    dense output whose speed is ``speed(s)`` [m/s]."""

    def __init__(self, t, speed):
        self.t = np.asarray(t, dtype=float)
        self.sol = lambda s: np.array([speed(s), 1.0, 0.0, 500.0])


#: the last step (0.5 s to 1.5 s) ends at a trough of 0.9 (s - 1.5)^2 - 0.1 m/s, from
#: 0.8 m/s: it crosses 0 downwards at s = 1.5 - 1/3, unseen at the step ends
TROUGH_BELOW_0 = _Step([0.0, 0.5, 1.5], lambda s: 0.9 * (s - 1.5) ** 2 - 0.1)


@pytest.mark.parametrize("step, V_stop, want", [
    (TROUGH_BELOW_0, 50.0, (1.5 - 1.0 / 3.0, "stall")),
    # a peak of 50.5 m/s over V_stop = 50.3 m/s, from 48.5 m/s: the crossing upwards
    (_Step([0.0, 0.5, 1.5], lambda s: 50.5 - 2.0 * (s - 1.5) ** 2), 50.3,
     (1.5 - math.sqrt(0.1), "V")),
    # from 60 m/s to a trough of -0.1 m/s: both crossings, the earlier (V_stop) is taken
    (_Step([0.0, 0.5, 1.5], lambda s: 60.1 * (s - 1.5) ** 2 - 0.1), 50.0,
     (1.5 - math.sqrt(50.1 / 60.1), "V")),
])
def test_a_crossing_inside_the_last_step_is_found(step, V_stop, want):
    t, tag = reference._missed_crossing(step, V_stop)
    assert tag == want[1]
    assert t == pytest.approx(want[0], rel=0, abs=2e-14)   # brentq's xtol, 1.5e-14 here


@pytest.mark.parametrize("step, V_stop", [
    (_Step([0.0, 0.5, 1.5], lambda s: 0.9 * (s - 1.5) ** 2 + 0.1), 50.0),   # trough above 0
    (_Step([0.0, 0.5, 1.5], lambda s: 50.5 - 2.0 * (s - 1.5) ** 2), 50.6),  # peak below V_stop
])
def test_no_crossing_inside_the_last_step_is_none(step, V_stop):
    assert reference._missed_crossing(step, V_stop) is None


def test_the_crossing_is_located_to_1e_14_of_the_step_end(monkeypatch):
    # xtol 1e-14 max(1, |t_e|) [s] and rtol 1e-15, well below the 1e-11 of the integration
    calls = []

    def brentq(f, a, b, **kw):
        calls.append((a, b, kw))
        return real(f, a, b, **kw)

    real = reference.brentq
    monkeypatch.setattr(reference, "brentq", brentq)
    reference._missed_crossing(TROUGH_BELOW_0, 50.0)
    assert calls == [(0.5, 1.5, {"xtol": 1e-14 * 1.5, "rtol": 1e-15})]


@pytest.mark.parametrize("w, omega", [(0.5, 0.5), (-0.3, 0.0)])
def test_the_net_force_at_rest_takes_the_spin_as_it_is(w, omega):
    # Eq. (1) at V = 0 under dynamic spin, a spin of 0.5 rad/s (and one below 0, taken as 0)
    p = {**model.NOMINAL, "alpha": 0.01, "b1": 0.1, "omega1": 100.0}
    tr = reference._Traj(p, "dynamic", True)
    x, M, R = 2.0, 520.0, 30000.0
    gs = model.G_EARTH * math.sin(math.radians(p["theta_deg"]))
    drag = (p["F0"] * (2.0 - math.exp(-p["alpha"] * x)) * p["Delta"]
            / (p["b1"] * p["omega1"] + p["b"] * p["a"] * omega + p["Delta"]))
    want = (1.0 - p["k_rot"]) * R + M * gs - drag
    assert reference._net_force_at_rest(tr, [0.0, x, w, M], R) == pytest.approx(want, rel=1e-13)


def test_the_segment_loop_gives_up_after_200_stretches(monkeypatch):
    # A solve_ivp stand-in whose every stretch ends at its last event without moving: a
    # frozen spin released (spin_restart), then stopped again (spin_stop), for ever.
    calls = []

    def run(fun, y0, t_span, events, rtol, method, dense=False):
        calls.append(len(events))
        hits = [np.array([])] * (len(events) - 1) + [np.array([t_span[0]])]
        return SimpleNamespace(y=np.array(y0, dtype=float)[:, None],
                               t=np.array([t_span[0]]), t_events=hits)

    monkeypatch.setattr(reference, "_run", run)
    tr = reference._Traj(dict(model.NOMINAL), "dynamic", True)
    with pytest.raises(RuntimeError,
                       match=r"^reference solver: too many spin or stall restarts$"):
        reference._segment(tr, [50.0, 0.0, 0.0, 530.0], 0.0, "matched", 515.0, -1.0, 1e6,
                           1e-11)
    assert len(calls) == 200


@pytest.mark.parametrize("name", ["stall restart", "stall restart 2"])
def test_after_a_restart_from_rest_the_next_extremum_is_a_peak(monkeypatch, name):
    # falling under a fixed thrust to the stall: a trough is looked for; at rest, none;
    # moving again from rest the speed can only rise: a peak
    looked_for = []

    def extremum_event(fun, rising, events, tags):
        looked_for.append("peak" if rising else "trough")
        return real(fun, rising, events, tags)

    real = reference._extremum_event
    monkeypatch.setattr(reference, "_extremum_event", extremum_event)
    inputs, V_opt, spin, engine, gravity = SCENARIOS[name]
    reference_mission(inputs, V_opt=V_opt, spin=spin, engine=engine, gravity=gravity)
    assert looked_for == ["trough", "peak"]


def test_a_burn_from_rest_whose_first_step_passes_its_peak():
    # V_ent = 0, a net force of +0.5 N at rest that the falling weight turns negative
    # within 12 ms: the penetrator creeps 2.3e-8 m. Until the sixth session the stall
    # event, armed from rest, found its root at the stretch's own start whenever the
    # first step passed the peak, and the stretch ran again 200 times (RuntimeError);
    # a rising speed now arms no stall event, its peak's event stopping it first.
    out = reference_mission({"V_ent": 0.0, "R": 22233.65}, V_opt=50.0, spin="constant",
                            engine="constant_thrust")
    assert out["L_ps"] == pytest.approx(2.282346477754034e-08, rel=1e-9)   # stored
    near = reference_mission({"V_ent": 1e-12, "R": 22233.65}, V_opt=50.0, spin="constant",
                             engine="constant_thrust")
    assert out["L_ps"] == pytest.approx(near["L_ps"], rel=1e-5)   # 1e-12 m/s changes little
