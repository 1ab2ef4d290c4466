version: 1
mode: sim
devices: [unclosed
