//! What spacemanip's commands write: atomic files and the output-directory policy,
//! `timeseries.csv` ([`output`]), the figures ([`figures`]), the HTML report with its 3-D
//! view ([`report`], [`scene`]) and the URDF's meshes ([`mesh`]), and the GIF animation
//! ([`animate`]), and what they draw of a run ([`track`], [`robot`]). Data in, files out:
//! no command-line parsing, no signals, no printing (warnings are returned to the caller).

#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod animate;
pub mod figures;
pub mod mesh;
pub mod output;
pub mod report;
pub mod robot;
pub mod scene;
pub mod track;
