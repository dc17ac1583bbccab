//! The inputs: one task per serial port with reopen on loss (`serial`), the IMU's own blocking
//! reader (`imu_reader`), gpsd's socket (`gpsd`), each port's state (`health`), and the watch
//! on IMU bytes that never decode or a rate far from the configured one (`input_watch`);
//! `ports` starts, watches and stops the tasks as one group.

pub mod gpsd;
pub mod health;
pub mod imu_reader;
pub mod input_watch;
pub mod ports;
pub mod serial;
