//! What outlives a run: the recording of every chunk as capture segments (`recorder`) and the
//! warm-start state file (`state_file`).

pub mod recorder;
pub mod state_file;
