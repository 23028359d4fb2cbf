"""Test systems for the level-set solver (not the vehicle game): the classic air3d pursuit-evasion game and
an isotropic (speed-only) pursuit game with a closed-form answer."""
