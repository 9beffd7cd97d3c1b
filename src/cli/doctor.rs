//! `msos doctor`: what msos finds on this machine, and what to do about what is missing.

use crate::geometry::Intrinsics;

#[derive(Debug, clap::Args)]
pub struct DoctorArgs {}

pub fn run(_args: DoctorArgs) -> anyhow::Result<super::ExitCode> {
    println!("intrinsics presets:");
    for name in Intrinsics::PRESET_NAMES {
        if let Some(k) = Intrinsics::preset(name) {
            println!("  {name}: fx={} fy={} cx={} cy={} size={:?}", k.fx(), k.fy(), k.cx(), k.cy(), k.size());
        }
    }
    Ok(super::ExitCode::Success)
}
