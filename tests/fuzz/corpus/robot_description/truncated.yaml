laser: [1, 2
