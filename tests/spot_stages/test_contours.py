import numpy as np

from spot_stages.contours import Contours, ContoursConfig


def test_outer_contours_only_and_filters():
    mask = np.zeros((40, 40), bool)
    mask[5:20, 5:20] = True
    mask[9:15, 9:15] = False  # a hole: no box of its own
    mask[30:32, 30:32] = True  # small
    boxes = Contours().extract(mask).xyxy.tolist()
    assert boxes == [[5, 5, 20, 20], [30, 30, 32, 32]]
    assert Contours(ContoursConfig(min_area=5)).extract(mask).xyxy.tolist() == [[5, 5, 20, 20]]
    assert Contours(ContoursConfig(max_size=10)).extract(mask).xyxy.tolist() == [[30, 30, 32, 32]]
