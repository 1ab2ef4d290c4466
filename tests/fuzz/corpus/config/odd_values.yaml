version: 1
mode: sim
simulation: {seed: -1, speed: .nan}
devices: {laser: [1,2], imu: {rate_hz: 1e999}}
