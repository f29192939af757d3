//! What the commands write: atomic files and the output-directory policy, `timeseries.csv`
//! ([`output`]), the figures ([`figures`]), the HTML report ([`report`]) and the GIF
//! animation ([`animate`]), and what they draw of a run ([`track`], [`robot`]).

pub mod animate;
pub mod figures;
pub mod mesh;
pub mod output;
pub mod report;
pub mod robot;
pub mod scene;
pub mod track;
