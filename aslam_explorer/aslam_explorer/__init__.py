"""The active-SLAM exploration loop: select a goal, plan, follow, repeat, return home."""
