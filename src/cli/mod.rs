//! The subcommands of the `photofuse` tool, one file each: argument structs and the code that
//! calls the library. No algorithm lives here.

pub mod cameras;
pub mod colorize;
pub mod demo;
pub mod inputs;
pub mod preprocess;
pub mod progress;
pub mod register;
pub mod render;
pub mod run;
pub mod sfm;
pub mod texture;
pub mod tiles;
