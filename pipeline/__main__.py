"""``python -m pipeline``: the Hydra application (see pipeline/app.py)."""

import gc

# The imports make hundreds of thousands of objects and no garbage: collecting while they run
# only costs time (0.1 s of a turn's 2 s). ``main`` freezes what they made and turns the
# collector back on.
gc.disable()

from pipeline.app import main  # noqa: E402

if __name__ == "__main__":
    main()
