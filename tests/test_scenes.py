import numpy as np
import pytest

from sim.scenes import (
    ROOM_TYPES,
    SPLITS,
    all_scene_names,
    plan_free_cells,
    resolve_scenes,
    scene_names,
    scene_spec,
    split_of,
)

TYPE_FURNITURE = {
    "kitchen": {"counter", "fridge", "stove"},
    "living_room": {"shelf", "tv_stand"},
    "bedroom": {"bed", "wardrobe"},
    "bathroom": {"bathtub", "vanity", "toilet"},
}


def test_120_scenes_with_disjoint_80_20_20_splits():
    names = all_scene_names()
    assert len(names) == len(set(names)) == 120
    splits = {s: set(scene_names(split=s)) for s in SPLITS}
    assert [len(splits[s]) for s in ("train", "val", "test")] == [80, 20, 20]
    assert not (splits["train"] & splits["val"]) and not (splits["train"] & splits["test"])
    assert not (splits["val"] & splits["test"])
    assert set().union(*splits.values()) == set(names)
    for t in ROOM_TYPES:
        assert [split_of(f"{t}_{i:02d}") for i in (1, 20, 21, 25, 26, 30)] == [
            "train",
            "train",
            "val",
            "val",
            "test",
            "test",
        ]


def test_groups_and_selections():
    assert resolve_scenes("kitchens") == [f"kitchen_{i:02d}" for i in range(1, 31)]
    assert len(resolve_scenes("living_rooms,bedrooms")) == 60
    assert resolve_scenes("kitchen_03") == ["kitchen_03"]
    assert len(resolve_scenes("all")) == 120
    assert resolve_scenes("bathrooms", split="test") == [f"bathroom_{i}" for i in range(26, 31)]
    assert resolve_scenes("kitchen_03,kitchens")[:2] == ["kitchen_03", "kitchen_01"]


@pytest.mark.parametrize("bad", ["kitchen_31", "kitchen_3", "garage_01", "kitchen", "allx"])
def test_unknown_scene_lists_valid_choices(bad):
    with pytest.raises(ValueError) as err:
        resolve_scenes(bad)
    msg = str(err.value)
    assert bad in msg and "kitchen_01" in msg and "living_rooms" in msg and "all" in msg


def test_scenes_are_deterministic_and_distinct():
    scene_spec.cache_clear()
    a = scene_spec("bedroom_07")
    scene_spec.cache_clear()
    b = scene_spec("bedroom_07")
    assert a == b
    assert scene_spec("bedroom_08") != a


@pytest.mark.parametrize("name", all_scene_names())
def test_every_scene_is_furnished_for_its_type_and_leaves_connected_floor(name):
    spec = scene_spec(name)
    kinds = {f.kind for f in spec.furniture}
    assert TYPE_FURNITURE[spec.room_type] <= kinds
    rects = [f.footprint for f in spec.furniture] + ([spec.notch] if spec.notch else [])
    for f in spec.furniture:  # inside the room, not in the notch
        x0, y0, x1, y1 = f.footprint
        assert -1e-9 <= x0 < x1 <= spec.width + 1e-9 and -1e-9 <= y0 < y1 <= spec.depth + 1e-9
    free = plan_free_cells(spec.width, spec.depth, rects)
    assert free.sum() >= 0.35 * free.size
    assert np.isclose(spec.width % 0.25, 0) and np.isclose(spec.depth % 0.25, 0)


def test_restored_objects_block_the_cells_their_poses_give():
    """restore_objects puts the grid's object cells back from the snapshot: they must be what the poses
    give when computed afresh (ObsNav's solvability search and the pushers rely on it)."""
    import numpy as np

    from sim.actions import Action
    from sim.config import WorldConfig
    from sim.world import World

    cfg = WorldConfig()
    cfg.camera.resolution = 40
    with World(cfg) as world:
        world.load_scene("bedroom_02")
        rng = np.random.default_rng(3)
        world.place_agent_random(rng)
        ids = world.spawn_random_objects(5, rng)
        snapshot = world.save_objects()
        before = {i: world.grid.object_cells(i).copy() for i in ids}
        for object_id in ids:  # push each, so that cells change
            world.push_object(object_id, np.array([1.0, 0.0]))
        assert any(not np.array_equal(before[i], world.grid.object_cells(i)) for i in ids)
        world.restore_objects(snapshot)
        restored = {i: world.grid.object_cells(i).copy() for i in ids}
        world._update_object_cells(world.objects)  # computed afresh from the poses
        for i in ids:
            assert np.array_equal(restored[i], world.grid.object_cells(i)), i
            assert np.array_equal(restored[i], before[i]), i
        assert world.step(Action.RotateLeft).success
