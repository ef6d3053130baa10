from diffusivegrain.predictors.poses import track_obstacles


def test_track_obstacles_keeps_identities_and_gates():
    out, spurious = track_obstacles([(0, 0), (10, 0), (300, 300)], [(10, 1), (0, 2), (50, 50)], gate_mm=20)
    assert out[0].tolist() == [0, 2] and out[1].tolist() == [10, 1] and out[2] is None
    assert spurious == 1
