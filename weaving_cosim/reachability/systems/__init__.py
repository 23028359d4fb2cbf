"""Test systems for the level-set solver (not the vehicle game): the classic air3d pursuit-evasion game and
an isotropic (speed-only) pursuit game with a closed-form answer, and the straight chase (the vehicle game
for two aligned cars in one lane, whose tube is the dominant strategies' play)."""
