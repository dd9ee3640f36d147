import unittest

from progress import Eta


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class EtaTest(unittest.TestCase):
    def test_the_time_left_follows_this_runs_pace(self):
        clock = Clock()
        eta = Eta(done=0, total=100, clock=clock)
        self.assertIsNone(eta.seconds(0))
        self.assertEqual(eta.text(0), "ETA ?")
        clock.t += 20.0  # 10 steps in 20 s: 2 s a step, 90 to go
        self.assertAlmostEqual(eta.seconds(10), 180.0)
        self.assertEqual(eta.text(10), "ETA 3 min 00 s")
        self.assertEqual(eta.seconds(100), 0.0)

    def test_a_resumed_run_counts_only_its_own_steps(self):
        clock = Clock()
        eta = Eta(done=4000, total=10000, clock=clock)
        clock.t += 60.0  # 100 steps in a minute: 5900 to go
        self.assertAlmostEqual(eta.seconds(4100), 3540.0)
        self.assertEqual(eta.text(4100), "ETA 59 min 00 s")
        clock.t += 3600.0  # 101 steps in 3660 s: 5899 to go, 213 766 s
        self.assertEqual(eta.text(4101), "ETA 59 h 22 min")


if __name__ == "__main__":
    unittest.main()
