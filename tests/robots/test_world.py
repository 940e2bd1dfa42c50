"""The simulated cell: friction and restitution mean what the physics says; same seed, same world."""

import cv2
import numpy as np
import pybullet as p
import pytest

from reasoning.errors import ConfigError, UnknownNameError
from robots.sim.world import G_MPS2, World, WorldConfig

NO_ARM = WorldConfig(load_robot=False)


def _slide(world, block, v0_mps):
    """Give `block` v0 along +x, let it stop; returns the distance travelled [m]."""
    world.step(20)  # settle on the lane
    x0 = world.body_state(block).position_m.copy()
    world.set_block_velocity(block, (v0_mps, 0.0, 0.0))
    world.settle(max_time_s=3.0)
    return world.body_state(block).position_m - x0


def test_a_block_friction_scale_multiplies_the_lane_mu():
    with World(seed=0, config=NO_ARM) as world:
        world.set_surface(0.4, restitution=0.5)
        block = world.add_block((0.4, 0.35))
        world.set_block_friction_scale(block, 0.5)
        d = _slide(world, block, 1.0)
    assert d[0] == pytest.approx(1.0 / (2 * 0.2 * G_MPS2), rel=0.03)


@pytest.mark.parametrize("mu, expected_m", [(0.2, 0.255), (0.4, 0.127), (0.6, 0.085)])
def test_block_at_1mps_stops_at_v2_over_2_mu_g(mu, expected_m):
    with World(seed=0, config=NO_ARM) as world:
        world.set_surface(mu, restitution=0.5)
        block = world.add_block((0.4, 0.35))
        d = _slide(world, block, 1.0)
    analytic = 1.0 / (2 * mu * G_MPS2)
    assert analytic == pytest.approx(expected_m, abs=1e-3)
    # measured 0.20 / 0.39 / 0.59 % short (1 ms steps, contact ERP 0.01): the README's "0.6 %"
    assert d[0] == pytest.approx(analytic, rel=0.0075)
    assert abs(d[1]) < 1e-3 and abs(d[2]) < 1e-4  # straight, stays on the lane


def _collide(alpha, m_a=0.1, m_b=0.1, mu=0.3, v0=1.2, x_a=0.40, x_b=0.55):
    """a slides into resting b. Returns v_a just before, v_a and v_b at the impulse [m/s],
    b's slide distance after the impact [m] and b's highest lift [m]."""
    with World(seed=0, config=NO_ARM) as world:
        world.set_surface(mu, restitution=alpha)
        a = world.add_block((x_a, 0.35), mass_kg=m_a)
        b = world.add_block((x_b, 0.35), mass_kg=m_b)
        world.step(20)
        z_b = world.body_state(b).position_m[2]
        world.set_block_velocity(a, (v0, 0, 0))
        va, vb, zb, touching = [], [], [], []
        for _ in range(2500):
            world.step(1)
            sa, sb = world.block_states()
            va.append(sa.velocity_mps[0])
            vb.append(sb.velocity_mps[0])
            zb.append(sb.position_m[2] - z_b)
            touching.append(bool(p.getContactPoints(a, b, physicsClientId=world.client)))
        slide_b = world.body_state(b).position_m[0] - x_b
    i0 = touching.index(True)
    k = i0 + int(np.argmax(vb[i0:i0 + 50]))  # the impulse: b's peak speed
    return va[i0 - 1], va[k], vb[k], slide_b, max(zb)


@pytest.mark.parametrize("alpha, m_a, mu, v0, x_a, x_b", [
    (0.0, 0.1, 0.3, 1.2, 0.40, 0.55), (0.5, 0.1, 0.3, 1.2, 0.40, 0.55),
    (0.9, 0.1, 0.3, 1.2, 0.40, 0.55), (0.5, 0.2, 0.3, 1.2, 0.40, 0.55),
    # a fast block on a high-friction lane: tripped on a rigid lane (b lifted 8 mm, -15 %)
    (0.7, 0.1, 0.35, 1.03, 0.32, 0.46), (0.92, 0.1, 0.45, 1.39, 0.35, 0.45),
])
def test_two_block_collision_matches_momentum_and_restitution(alpha, m_a, mu, v0, x_a, x_b):
    m_b = 0.1
    va0, va1, vb1, slide_b, lift_b = _collide(alpha, m_a, m_b, mu, v0, x_a, x_b)
    va1_ref = (m_a - alpha * m_b) * va0 / (m_a + m_b)
    vb1_ref = m_a * (1 + alpha) * va0 / (m_a + m_b)
    # Measured at 1 ms, contact ERP 0.01, spring-damper lane over these 6 cases: b's speed within
    # 0.28 %, its speed from its slide within 0.42 %, a within 0.97 % of the incoming speed
    # (PyBullet's default ERP 0.2 gave b +2.5 to +11 % by slide distance).
    assert vb1 == pytest.approx(vb1_ref, rel=0.005)
    assert abs(va1 - va1_ref) < 0.015 * va0
    # What curling needs: b then slides v_b^2 / (2 mu g) and stays on the lane.
    assert np.sqrt(2 * mu * G_MPS2 * slide_b) == pytest.approx(vb1_ref, rel=0.0075)
    assert lift_b < 1e-4
    # Invariants: momentum not created, kinetic energy never grows.
    assert m_a * va1 + m_b * vb1 <= m_a * va0 * 1.001
    assert m_a * va1**2 + m_b * vb1**2 <= m_a * va0**2 * 1.001


def test_block_does_not_bounce_on_the_lane_even_when_blocks_are_elastic():
    with World(seed=0, config=NO_ARM) as world:
        world.set_surface(0.4, restitution=1.0)
        block = world.add_block((0.5, 0.35))
        z_rest = world.body_state(block).position_m[2]
        pos, quat = p.getBasePositionAndOrientation(block, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(block, (pos[0], pos[1], z_rest + 0.02), quat,
                                          physicsClientId=world.client)
        z = []
        for _ in range(300):
            world.step(1)
            z.append(world.body_state(block).position_m[2])
    landed = int(np.argmax(np.asarray(z) < z_rest + 1e-3))
    assert max(z[landed:]) - z_rest < 1e-3  # restitution on the lane is 0: no rebound


def test_same_seed_same_shot_bit_for_bit_and_another_seed_differs():
    def shot(seed):
        with World(seed=seed, config=NO_ARM) as world:
            world.set_surface(0.3, restitution=0.6)
            a = world.add_block((0.40, 0.35), jitter_m=0.005)
            world.add_block((0.60, 0.35), jitter_m=0.005)
            world.step(10)
            world.set_block_velocity(a, (1.3, 0.02, 0))
            world.step(1500)
            return np.concatenate([s.position_m for s in world.block_states()])

    first, again, other = shot(3), shot(3), shot(4)
    assert np.array_equal(first, again)
    assert not np.allclose(first, other)


def test_camera_sees_the_tool_marker_at_its_true_pose():
    with World(seed=0) as world:
        image = world.render()
        K, T_world_cam = world.camera_K, world.T_world_cam
        T_true = world.T_world_marker()
        size = world.config.tool.marker_size_m
        marker_id = world.config.tool.marker_id
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    assert ids is not None and ids.ravel().tolist() == [marker_id]
    s = size / 2
    obj = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]])
    ok, rvec, tvec = cv2.solvePnP(obj, corners[0][0], K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    assert ok
    T_cam_marker = np.eye(4)
    T_cam_marker[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_cam_marker[:3, 3] = tvec.ravel()
    T_est = T_world_cam @ T_cam_marker
    assert np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]) < 3e-3  # 3 mm at 0.5 m
    assert np.degrees(np.arccos(np.clip(T_est[:3, 2] @ T_true[:3, 2], -1, 1))) < 2.0


def test_bad_surface_and_block_arguments_are_refused_with_the_value():
    with World(seed=0, config=NO_ARM) as world:
        with pytest.raises(ConfigError, match=r"mu=-0.1"):
            world.set_surface(-0.1, 0.5)
        with pytest.raises(ConfigError, match=r"restitution=1.5"):
            world.set_surface(0.3, 1.5)
        with pytest.raises(UnknownNameError, match=r"'floor'.*lane, patch, both"):
            world.set_surface(0.3, 0.5, which="floor")
        with pytest.raises(ConfigError, match=r"nan"):
            world.add_block((np.nan, 0.3))
