"""LD-OEM 1000 device model used by aslam_sim.ld_oem_emulator."""
