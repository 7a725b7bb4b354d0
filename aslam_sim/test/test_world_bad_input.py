"""World files with bad aslam_* keys: a WorldError naming the file and the key."""

import numpy as np
from PIL import Image
import pytest
import yaml

from aslam_sim.world import World, WorldError


def _world(tmp_path, **meta):
    pixels = np.full((6, 6), 254, np.uint8)
    Image.fromarray(pixels).save(tmp_path / 'w.pgm', format='PPM')
    doc = {'image': 'w.pgm', 'resolution': 0.5, 'origin': [0.0, 0.0, 0.0], **meta}
    (tmp_path / 'w.yaml').write_text(yaml.safe_dump(doc))
    return tmp_path / 'w.yaml'


@pytest.mark.parametrize('meta, says', [
    ({'aslam_start_pose': ['a', 'b', 'c']}, 'aslam_start_pose must be a list of 3 finite'),
    ({'aslam_start_pose': [1.0, 1.0]}, 'aslam_start_pose'),
    ({'aslam_start_pose': [1.0, float('nan'), 0.0]}, 'aslam_start_pose'),
    ({'aslam_aoi': [0, 1, 0, 'x']}, 'aslam_aoi must be a list of 4'),
    ({'aslam_aoi': [2.0, 1.0, 0.0, 1.0]}, 'aslam_aoi must be [x_min, x_max, y_min, y_max]'),
    ({'aslam_glass_map': ['g.yaml']}, 'aslam_glass_map must be a map yaml file name'),
    ({'aslam_glass_map': 'missing_glass.yaml'}, 'glass map'),
    ({'origin': ['a', 'b', 'c']}, "key 'origin'"),
])
def test_bad_world_keys_name_the_file_and_key(tmp_path, meta, says):
    path = _world(tmp_path, **meta)
    with pytest.raises(WorldError) as info:
        World.load(path)
    assert str(path) in str(info.value) and says in str(info.value), info.value


def test_a_good_world_file_still_loads(tmp_path):
    w = World.load(_world(tmp_path, aslam_start_pose=[1.5, 1.5, 0.0],
                          aslam_aoi=[0.0, 3.0, 0.0, 3.0], aslam_name=7))
    assert w.start_pose == (1.5, 1.5, 0.0) and w.aoi == (0.0, 3.0, 0.0, 3.0) and w.name == '7'


def test_the_sim_node_names_a_bad_world_file_and_exits_2(launch, tmp_path):
    path = _world(tmp_path, origin=['a', 'b', 'c'])
    sim = launch('aslam_sim', 'sim', {'world': str(path)})
    assert sim.proc.wait(30.0) == 2, sim.output()
    fatal = [line for line in sim.output().splitlines() if 'FATAL' in line]
    assert len(fatal) == 1 and str(path) in fatal[0] and "'origin'" in fatal[0], sim.output()
    assert 'Traceback' not in sim.output()
