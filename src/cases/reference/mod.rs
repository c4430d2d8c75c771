//! Reference solutions runs are scored against: exact series and published data.

pub mod heat_plate;
