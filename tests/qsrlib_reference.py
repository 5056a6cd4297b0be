"""QSRLib's per-frame QSR computations, transcribed into Python 3: the test oracle for agent.core.features.

Used ONLY by tests and bench/qsr_throughput.py, never by the agent. Transcribed from
repository strands-project/strands_qsr_lib (QSRLib, Gatsoulis et al. 2016), files:

- qsr_lib/src/qsrlib_qsrs/qsr_cardinal_direction.py          @ ba69f9698f5f5cb660ab9ab199d6b957b83c8101
- qsr_lib/src/qsrlib_qsrs/qsr_arg_relations_distance.py      @ 0b9a5ed4a649a5a8db054abbb81c9f535f1db661
- qsr_lib/src/qsrlib_qsrs/qsr_arg_relations_abstractclass.py @ b35bd2116aba2079d65741a9066627b67545e406
- qsr_lib/src/qsrlib_qsrs/qsr_moving_or_stationary.py        @ 2fc277049c7e429e378ab1b0a0d8d4c2d108bfa6
- qsr_lib/src/qsrlib_qsrs/qsr_qtc_simplified_abstractclass.py @ 8f11bb6e7443736194c4c68c2b1db2c91bd52eec
- qsr_lib/src/qsrlib_qsrs/qsr_qtc_c_simplified.py            @ 10b8e975c445d0a393c3fe6b8333aae806b602ea
  (and from the abstract class, _collapse_similar_states and _validate_qtc_sequence, for agent.qsrlib)

The function bodies keep QSRLib's arithmetic statement for statement (the changes are
Python 3 syntax, methods turned into functions, Object_State replaced by plain numbers).
The `*_frames` drivers at the end are ours: naive loops over frames and pairs that call
the transcribed functions the way QSRLib's make_world_qsr_trace does (QTC_C with
no_collapse=True and validate=False, so one state per frame from the second frame on).
"""

from __future__ import annotations

import math

import numpy as np

# --- qsr_cardinal_direction.py: QSR_Cardinal_Direction ---------------------------------

CARDIR_RELATIONS = ("n", "ne", "e", "se", "s", "sw", "w", "nw", "eq")


def cardir_compute_qsr(data1, data2):
    """data1, data2: bounding boxes (x1, y1, x2, y2). Returns the cardir of data1 w.r.t. data2."""
    # Finds the differnece between the centres of each object
    dx = ((data2[0] + data2[2]) / 2.0) - ((data1[0] + data1[2]) / 2.0)
    dy = ((data2[1] + data2[3]) / 2.0) - ((data1[1] + data1[3]) / 2.0)

    if dx == 0 and dy == 0:
        return "eq"

    # Calculate the angle of the line between the two objects (in degrees)
    angle = (math.atan2(dx, dy) * (180 / math.pi)) + 22.5

    # If that angle is negative, invert it
    if angle < 0.0:
        angle = 360.0 + angle

    # Lookup labels and return answer
    return _direction_switch(math.floor(((angle) / 45.0)))


def _direction_switch(x):
    return {
        0: "s",
        1: "sw",
        2: "w",
        3: "nw",
        4: "n",
        5: "ne",
        6: "e",
        7: "se",
    }.get(x)


# --- qsr_arg_relations_*.py: QSR_Arg_Relations_Distance (argd) --------------------------


def argd_relations_and_values(qsr_relations_and_values):
    """__populate_possible_relations_and_values: labels and thresholds sorted by threshold."""
    ret_relations = []
    ret_values = []
    sorted_by_v = sorted(qsr_relations_and_values.items(), key=lambda kv: kv[1])
    for i in sorted_by_v:
        ret_relations.append(i[0])
        ret_values.append(i[1])
    return ret_relations, ret_values


def argd_compute_qsr(x1, y1, x2, y2, all_possible_relations, all_possible_values, z1=math.nan, z2=math.nan):
    """_compute_qsr: in 2D when either z is NaN (2D points), else in 3D."""
    if np.isnan(z1) or np.isnan(z2):
        d = np.sqrt(np.square(x1 - x2) + np.square(y1 - y2))
    else:
        d = np.sqrt(np.square(x1 - x2) + np.square(y1 - y2) + np.square(z1 - z2))
    for thres, relation in zip(all_possible_values, all_possible_relations):
        if d <= thres:
            return relation
    return all_possible_relations[-1]


# --- qsr_moving_or_stationary.py: QSR_Moving_or_Stationary --------------------------------


def mos_compute_qsr(x1, y1, x2, y2, quantisation_factor):
    """data1 = (x1, y1) at the later timestamp, data2 = (x2, y2) at the earlier one."""
    return "m" if np.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2) > quantisation_factor else "s"


# --- qsr_qtc_simplified_abstractclass.py: QSR_QTC_Simplified_Abstractclass ---------------


def _translate(point, trans_vec):
    point_array = np.array(point)
    point_array = point_array + np.array(trans_vec)
    return point_array


def _orthogonal_line(point, line):
    res = np.array(point)
    line = np.array(line)

    res = np.append(res, -1 * line[3])
    res = np.append(res, line[2])

    res[2] = res[0] + res[2]
    res[3] = res[1] + res[3]

    return res


def _test_constraint(pos, line, quantisation_factor=0, constraint=""):
    x0 = pos[-1, 0]
    y0 = pos[-1, 1]
    x1 = line[0, 0]
    y1 = line[0, 1]
    x2 = line[1, 0]
    y2 = line[1, 1]
    test = (x0 - x1) * (y2 - y1) - (x2 - x1) * (y0 - y1)

    d = np.abs(
        np.linalg.det(
            np.append(
                [line[1, 0:2] - line[0, 0:2]],
                [pos[-1, 0:2] - line[0, 0:2]]
            ).reshape(-1, 2)
        )
    ) / np.linalg.norm(line[1, 0:2] - line[0, 0:2])

    res = 0
    if test > 0 and np.abs(d) > quantisation_factor:
        res = -1
    elif test < 0 and np.abs(d) > quantisation_factor:
        res = 1

    # Side constraints need to be inverted to give the correct qtc state
    return res * -1 if constraint == "side" else res


def create_qtc_representation(pos_k, pos_l, quantisation_factor=0):
    """pos_k, pos_l: [x_prev, y_prev, x_now, y_now]. Returns [q1, q2, q4, q5] = [k[0], l[0], k[1], l[1]]."""
    pos_k = np.array(pos_k).reshape(-1, 2)
    pos_l = np.array(pos_l).reshape(-1, 2)

    # Creating double cross, RL_ext being the connecting line, trans_RL_k
    # and l being the orthogonal lines going through k and l respectively.
    RL_ext = np.append(
        _translate(pos_k[-2], (pos_k[-2] - pos_l[-2]) / 2),
        _translate(pos_l[-2], (pos_l[-2] - pos_k[-2]) / 2)
    ).reshape(-1, 2)
    rot_RL = _orthogonal_line(
        pos_k[-2],
        np.append(pos_k[-2], (pos_l[-2] - pos_k[-2]))
    ).reshape(-1, 2)
    trans_RL_k = _translate(
        [rot_RL[0], rot_RL[1]],
        (rot_RL[0] - rot_RL[1]) / 2
    )
    trans_RL_l = _translate(
        trans_RL_k[0:2],
        (pos_l[-2] - pos_k[-2])
    )

    # Test constraints for k
    k = np.append(
        _test_constraint(
            pos_k,
            trans_RL_k,
            quantisation_factor=quantisation_factor),
        _test_constraint(
            pos_k,
            RL_ext,
            quantisation_factor=quantisation_factor,
            constraint="side")
    )

    # Test constraints for l
    l = np.append(
        _test_constraint(
            pos_l,
            np.array([  # Needs to be turned around to determine correct side
                [trans_RL_l[1, 0], trans_RL_l[1, 1]],
                [trans_RL_l[0, 0], trans_RL_l[0, 1]]
            ]),
            quantisation_factor=quantisation_factor),
        _test_constraint(
            pos_l,
            np.array([  # Needs to be turned around to determine correct side
                [RL_ext[1, 0], RL_ext[1, 1]],
                [RL_ext[0, 0], RL_ext[0, 1]]
            ]),
            quantisation_factor=quantisation_factor,
            constraint="side")
    )

    return np.array([k[0], l[0], k[1], l[1]])


def collapse_similar_states(qtc, qtc_type="c"):
    """_collapse_similar_states (QTC states as rows of -1/0/1; 'b' keeps the first two columns)."""
    if len(qtc.shape) == 1:
        return qtc  # Only one state in chain.

    if qtc_type == "b":
        qtc = qtc[:, 0:2].copy()

    qtc = qtc[np.concatenate(([True], np.any(qtc[1:] != qtc[:-1], axis=1)))]
    return qtc


def validate_qtc_sequence(qtc, qtc_type="c"):
    """_validate_qtc_sequence: illegal transitions get the intermediate states inserted."""
    if len(qtc.shape) == 1:
        return np.array(qtc)  # Only one state in chain.

    if qtc_type == "b":
        qtc = qtc[:, 0:2]

    legal_qtc = np.array([qtc[0, :]])

    for i in range(1, qtc.shape[0]):
        insert = np.array(qtc[i, :].copy())
        # self transition = 0, transition form - to + and vice versa = 2
        # transitions from - to 0 or + to 0 and vice versa = 1
        insert[np.abs(qtc[i - 1, :] - insert) > 1] = 0

        # find invalid transitions according to CND
        for j1 in range(0, len(qtc[i, :]) - 1):
            for j2 in range(j1 + 1, len(insert)):
                if np.sum(np.abs(qtc[i - 1, [j1, j2]])) == 1 \
                        and np.sum(np.abs(insert[[j1, j2]])) == 1:
                    if np.nanmax(np.abs(qtc[i - 1, [j1, j2]] - insert[[j1, j2]])) > 0 \
                            and np.sum(qtc[i - 1, [j1, j2]] - insert[[j1, j2]]) != 1:
                        insert[[j1, j2]] = 0

        if not np.array_equal(insert[np.logical_not(np.isnan(insert))], qtc[i, np.logical_not(np.isnan(insert))]):
            legal_qtc = np.append(legal_qtc, [insert], axis=0)

        legal_qtc = np.append(legal_qtc, [qtc[i, :]], axis=0)

    return legal_qtc


def create_qtc_string(qtc):
    return ",".join(map(str, qtc.astype(int))).replace("-1", "-").replace("1", "+")


# --- Our naive drivers: loops over frames and pairs, labels as strings, None = undefined ----


def cardir_frames(pos):
    """[t][i][j] label of cardir(i w.r.t. j) for points as degenerate bounding boxes; None on the diagonal."""
    n_frames, n = pos.shape[:2]
    out = []
    for t in range(n_frames):
        rows = []
        for i in range(n):
            xa, ya = float(pos[t, i, 0]), float(pos[t, i, 1])
            a = [xa, ya, xa, ya]
            row = []
            for j in range(n):
                b = [float(pos[t, j, 0]), float(pos[t, j, 1])]
                row.append(None if i == j else cardir_compute_qsr(a, [b[0], b[1], b[0], b[1]]))
            rows.append(row)
        out.append(rows)
    return out


def argd_frames(pos, qsr_relations_and_values, z=None):
    relations, values = argd_relations_and_values(qsr_relations_and_values)
    n_frames, n = pos.shape[:2]
    h = np.full((n_frames, n), np.nan) if z is None else z
    return [[[None if i == j else argd_compute_qsr(float(pos[t, i, 0]), float(pos[t, i, 1]),
                                                   float(pos[t, j, 0]), float(pos[t, j, 1]), relations, values,
                                                   float(h[t, i]), float(h[t, j]))
              for j in range(n)] for i in range(n)] for t in range(n_frames)]


def mos_frames(pos, quantisation_factor):
    n_frames, n = pos.shape[:2]
    out = [[None] * n]
    for t in range(1, n_frames):
        out.append([mos_compute_qsr(float(pos[t, o, 0]), float(pos[t, o, 1]),
                                    float(pos[t - 1, o, 0]), float(pos[t - 1, o, 1]), quantisation_factor)
                    for o in range(n)])
    return out


def qtc_c_frames(pos, quantisation_factor):
    """[t][k][l] the QTC_C string 'q1,q2,q4,q5' for the pair (k, l), None on frame 0 and the diagonal."""
    n_frames, n = pos.shape[:2]
    out = [[[None] * n for _ in range(n)]]
    with np.errstate(invalid="ignore"):  # QSRLib divides 0 by 0 when k and l coincide (d is NaN: state 0)
        _qtc_loop(pos, quantisation_factor, out)
    return out


def _qtc_loop(pos, quantisation_factor, out):
    n_frames, n = pos.shape[:2]
    for t in range(1, n_frames):
        rows = []
        for k in range(n):
            row = []
            for l in range(n):
                if k == l:
                    row.append(None)
                    continue
                pk = [float(pos[t - 1, k, 0]), float(pos[t - 1, k, 1]), float(pos[t, k, 0]), float(pos[t, k, 1])]
                pl = [float(pos[t - 1, l, 0]), float(pos[t - 1, l, 1]), float(pos[t, l, 0]), float(pos[t, l, 1])]
                row.append(create_qtc_string(create_qtc_representation(pk, pl, quantisation_factor)))
            rows.append(row)
        out.append(rows)


def move_dir_frames(pos, quantisation_factor):
    """Not a QSRLib QSR: mos between frames, and cardir(data1 = now, data2 = previous) when moving."""
    n_frames, n = pos.shape[:2]
    out = [[None] * n]
    for t in range(1, n_frames):
        row = []
        for o in range(n):
            x1, y1 = float(pos[t, o, 0]), float(pos[t, o, 1])
            x0, y0 = float(pos[t - 1, o, 0]), float(pos[t - 1, o, 1])
            if mos_compute_qsr(x1, y1, x0, y0, quantisation_factor) == "s":
                row.append("none")
            else:
                row.append(cardir_compute_qsr([x1, y1, x1, y1], [x0, y0, x0, y0]))
        out.append(row)
    return out
