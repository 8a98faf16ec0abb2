"""Point identity that survives the code's growth, and a fingerprint that catches results
moving without a revision (bemsweep/sweep/config.py: MODEL_REVISION, MODEL_REVISIONS).

The golden ids and the fingerprints are regression values: this code's own output, taken
when they were last deliberately changed (the split's revision 1, 2026-12-15; the rigid
and full-coupling ids and fingerprints are those of the code before it, unchanged; the
tilted point's and the neo-Hookean's, 2026-12-24, when off-plane points took the orbit
revision and solids their own)."""

import dataclasses

import numpy as np
import pytest

from bemsweep import scene as scene_module
from bemsweep.dynamics import simulate
from bemsweep.scene import TimeSettings, scene_from_dict
from bemsweep.sweep.config import model_family, point_id, revisions

GOLDEN_IDS = {
    "c45d05212c1abc50": {},
    "18171e80ff775301": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 10.0},
                         "wall": {"height": 3.0}, "mesh": {"level": 1}},
    "4d72277b1bf5ef0e": {"particle": {"shape": "prolate", "aspect_ratio": 0.5}, "flow": {"capillary_number": 0.1},
                         "wall": {"height": 3.0}, "time": {"t_end": 40.0, "dt": 0.05}},
    "a4606afb45c07858": {"flow": {"capillary_number": 0.1}, "effects": {"deformation_velocity": True},
                         "time": {"scheme": "ros2"}},
    # the neo-Hookean solid with its solid revision 1 (2026-12-24)
    "25eeb777c9654044": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0,
                                      "material": "neo_hookean", "poisson_ratio": 0.5},
                         "flow": {"capillary_number": 0.15}, "effects": {"deformation_velocity": True},
                         "wall": {"height": 2.0}, "mesh": {"level": 1},
                         "time": {"t_end": 1.0, "dt": 0.1, "scheme": "ros2"}},
    # the full coupling's default since 2026-12-24: ros34pw2 under control (revision 1, tolerance 1e-3,
    # first and largest step 0.2, records every 0.02)
    "2258b26c3fe4b7a4": {"flow": {"capillary_number": 0.1}, "effects": {"deformation_velocity": True}},
    # off the shear plane: particle.tilt with the orbit revision 1 (2026-12-24)
    "d3e48dc13a81e40c": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "tilt": 40.0}, "mesh": {"level": 1}},
}


@pytest.mark.parametrize("pid", sorted(GOLDEN_IDS))
def test_golden_ids_are_stable(pid):
    """A change here loses every stored sweep's records: only a revision bump may do it
    (then update these ids with it)."""
    assert point_id(scene_from_dict(GOLDEN_IDS[pid])) == pid


def test_a_key_added_with_a_default_keeps_existing_ids():
    """Give TimeSettings a new knob (as a later version would) and register its default in
    KEYS_ADDED_LATER: a point at the default keeps its id, one off it gets a new id."""
    tables = GOLDEN_IDS["4d72277b1bf5ef0e"]
    before = point_id(scene_from_dict(tables))
    knob = scene_module.key(0.5, "a knob of a later version", lo=0.0, hi=1.0)
    grown = dataclasses.make_dataclass("TimeSettings", [("new_knob", float, knob)], bases=(TimeSettings,), frozen=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(scene_module.TABLES, "time", grown)
        mp.setitem(scene_module.KEYS_ADDED_LATER, "time.new_knob", 0.5)
        at_default = scene_from_dict(tables)
        assert "new_knob" in at_default.to_dict()["time"]  # the key is really there
        assert point_id(at_default) == before
        off = scene_from_dict({**tables, "time": {**tables["time"], "new_knob": 0.7}})
        assert point_id(off) != before
        mp.delitem(scene_module.KEYS_ADDED_LATER, "time.new_knob")
        assert point_id(at_default) != before  # unregistered, the new key would have moved every id


def test_keys_a_model_does_not_read_leave_its_ids_alone():
    full = scene_from_dict(GOLDEN_IDS["a4606afb45c07858"])
    assert point_id(full) == point_id(full.replace(**{"time.contraction_limit": 0.5}))  # the split's only
    split = scene_from_dict(GOLDEN_IDS["4d72277b1bf5ef0e"])
    assert point_id(split) != point_id(split.replace(**{"time.contraction_limit": 0.5}))


# one short run per model, its end state: centroid x, z, inclination, D, volume
FINGERPRINT_CASES = {
    "rigid": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0}, "wall": {"height": 2.0},
              "mesh": {"level": 1}, "time": {"t_end": 1.0, "dt": 0.1}},
    "split": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0},
              "flow": {"capillary_number": 0.15}, "wall": {"height": 2.0}, "mesh": {"level": 1},
              "time": {"t_end": 1.0, "dt": 0.1, "contraction_every": 1, "contraction_limit": 0.55,
                       "fixed_point_tolerance": 1e-12}},  # (a looser one makes the end state hang on roundoff)
    "full_coupling": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0},
                      "flow": {"capillary_number": 0.15}, "effects": {"deformation_velocity": True},
                      "wall": {"height": 2.0}, "mesh": {"level": 1},
                      "time": {"t_end": 1.0, "dt": 0.1, "scheme": "ros2"}},
    # the full coupling's default scheme, ros34pw2 under step-size control, with its revision
    "ros34pw2": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0},
                 "flow": {"capillary_number": 0.15}, "effects": {"deformation_velocity": True},
                 "wall": {"height": 2.0}, "mesh": {"level": 1}, "time": {"t_end": 1.0, "dt": 0.1}},
    # the neo-Hookean solid, in the full coupling's family with a revision of its own (reruns with one
    # thread or two agree to 8e-11)
    "neo_hookean": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0,
                                 "material": "neo_hookean", "poisson_ratio": 0.5},
                    "flow": {"capillary_number": 0.15}, "effects": {"deformation_velocity": True},
                    "wall": {"height": 2.0}, "mesh": {"level": 1},
                    "time": {"t_end": 1.0, "dt": 0.1, "scheme": "ros2"}},
    # the Mooney-Rivlin solid, the neo-Hookean's case with C2 / (C1 + C2) = 0.3
    "mooney_rivlin": {"particle": {"shape": "prolate", "aspect_ratio": 0.5, "orientation": 20.0,
                                   "material": "mooney_rivlin", "poisson_ratio": 0.5, "mooney_rivlin_ratio": 0.3},
                      "flow": {"capillary_number": 0.15}, "effects": {"deformation_velocity": True},
                      "wall": {"height": 2.0}, "mesh": {"level": 1},
                      "time": {"t_end": 1.0, "dt": 0.1, "scheme": "ros2"}},
}
# (the gap of tests/test_channel.py's kernel check: one table for the session)
FINGERPRINT_CASES["channel"] = {**FINGERPRINT_CASES["rigid"], "wall": {"height": 2.0, "kind": "channel", "gap": 8.0}}
#: the model family of a case named for its solid, its boundary or its scheme
FAMILY = {"neo_hookean": "full_coupling", "ros34pw2": "full_coupling", "mooney_rivlin": "full_coupling",
          "channel": "rigid"}
#: model -> (the revisions the values were taken at, the values); regression values (see the module docstring)
FINGERPRINTS = {
    "rigid": ({"model_revision": 4}, [1.93524716964, 2.00009367001, 8.3641346182, 0.333333333333, 4.17953261859]),
    "split": ({"model_revision": 4, "split_revision": 1},
              [1.93187744128, 2.00367358777, 17.8553319736, 0.446990614386, 4.18641210154]),
    "full_coupling": ({"model_revision": 4, "full_coupling_revision": 2},
                      [1.9675369816, 2.00783320078, 15.5472287623, 0.438048665959, 4.18544076244]),
    # taken 2026-12-24 when ros34pw2 under control became the full coupling's default (tolerance 1e-3)
    "ros34pw2": ({"model_revision": 4, "full_coupling_revision": 2, "time_stepper_revision": 1},
                 [1.9636361074994235, 2.0064327386497314, 15.799180399671855, 0.43943218957279256, 4.187129811042461]),
    # taken 2026-12-24 when the solid revision was introduced (issue 24's silent bug)
    "neo_hookean": ({"model_revision": 4, "full_coupling_revision": 2, "solid_revision": 1},
                    [1.96986514373, 2.00910338656, 15.8653989616, 0.439531302345, 4.17953262276]),
    # taken 2026-12-24 when the Mooney-Rivlin solid came, at its revision 1
    "mooney_rivlin": ({"model_revision": 4, "full_coupling_revision": 2, "solid_revision": 1},
                      [1.9708583144578091, 2.0105879403122455, 15.875769423881593, 0.439039526327866, 4.179532619837219]),
    # taken 2026-12-24 when the channel came, at its revision 1 (the rigid case between walls 8 a apart);
    # revision 2 (tables reaching 4.5 semi-axes, not 3.2) moves a body only near the old reach, not this one
    "channel": ({"model_revision": 4, "boundary_revision": 2},
                [1.9465343418307615, 1.9999563178152648, 8.357317178905078, 0.3333333333333344, 4.1795326185943305]),
}


@pytest.mark.parametrize("model", sorted(FINGERPRINT_CASES))
def test_results_move_only_with_a_revision(model):
    """Reruns are bitwise identical here; across machines (BLAS, thread counts) the end
    state agrees to ~1e-12, so 1e-9 is a change of the numerics.  If this fails: results
    moved, so bump the model's revision in bemsweep/sweep/config.py (old records are then
    not reused) and record the new values and revisions here, with the date."""
    sc = scene_from_dict(FINGERPRINT_CASES[model])
    assert model_family(sc) == FAMILY.get(model, model)
    taken_at, expected = FINGERPRINTS[model]
    rec, status, reason, _ = simulate(sc)
    assert status == "completed", reason
    values = [rec.centroid[-1][0], rec.centroid[-1][2], rec.inclination[-1], rec.taylor_deformation[-1],
              rec.volume[-1]]
    moved = not np.allclose(values, expected, rtol=1e-9, atol=0.0)
    assert revisions(sc) == taken_at or moved, (
        f"{model}: the revision changed but the results did not; undo the bump")
    assert revisions(sc) != taken_at or not moved, (
        f"{model}: results moved ({values} against {expected}) but the revision is still {taken_at}: bump it")
    assert not moved and revisions(sc) == taken_at, f"{model}: record the new fingerprint {values} at {revisions(sc)}"
    if model == "split":  # the case reaches ab2's adaptive extrapolation and the fixed point past the limit
        assert 0.55 < np.nanmax(rec.contraction) < 0.6 and sum(rec.shape_iterations) > 0


def test_an_integer_for_a_float_key_is_the_same_point():
    written_int = scene_from_dict({"wall": {"height": 3}, "flow": {"capillary_number": 1}, "time": {"t_end": 40}})
    written_float = scene_from_dict({"wall": {"height": 3.0}, "flow": {"capillary_number": 1.0},
                                     "time": {"t_end": 40.0}})
    assert point_id(written_int) == point_id(written_float)
    assert isinstance(written_int.wall.height, float) and isinstance(written_int.mesh.level, int)


def test_every_component_with_a_revision_has_a_fingerprint():
    """A solid, a boundary or a model family that declares a revision has a fingerprint case
    taken at it, so its results cannot move unnoticed (one without a revision moves with its
    family's; the wall is in the split's and the full coupling's cases)."""
    from bemsweep.boundaries import BOUNDARIES
    from bemsweep.solids import SOLIDS
    from bemsweep.sweep.config import MODEL_REVISIONS

    for family, revision in MODEL_REVISIONS.items():
        assert FINGERPRINTS[family][0][f"{family}_revision"] == revision
    for name, solid in SOLIDS.items():
        if solid.revision is not None:
            assert FINGERPRINTS[name][0]["solid_revision"] == solid.revision, name
            assert FINGERPRINT_CASES[name]["particle"]["material"] == name
    for name, boundary in BOUNDARIES.items():
        if boundary.revision is not None:
            assert FINGERPRINTS[name][0]["boundary_revision"] == boundary.revision, name
            assert scene_from_dict(FINGERPRINT_CASES[name]).boundary == name
    assert any(scene_from_dict(case).boundary == "plane" for case in FINGERPRINT_CASES.values())
