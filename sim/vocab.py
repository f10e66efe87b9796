"""The world's names that data and models need, without the physics engine: object categories and
variants, and the kinds of physics anomaly. ``import sim.vocab`` (like ``sim.actions``) loads no
pybullet, so ``data/`` and ``nie_models/`` never do."""

CATEGORIES: tuple[str, ...] = (
    "AlarmClock", "Apple", "ArmChair", "Box", "Bread", "Chair", "Desk", "DiningTable", "DogBed",
    "GarbageCan", "Laptop", "Lettuce", "Microwave", "Pillow", "Pot", "SideTable", "Sofa", "Stool",
    "Television", "Tomato",
)  # fmt: skip
NUM_CATEGORIES = len(CATEGORIES)
VARIANTS = (1, 2, 3, 4, 5)
TRAIN_VARIANTS = (1, 2, 3, 4)
TEST_VARIANTS = (5,)
ANOMALY_KINDS = ("not_finite", "left_room", "in_floor", "interpenetration", "not_at_rest")
