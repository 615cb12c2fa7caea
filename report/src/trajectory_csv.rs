//! An evaluation's trajectory as CSV: per frame the controller's target, the path at the
//! robot's progress, the localized estimate and the ground truth.

use anyhow::Context;
use gaitfarm_worker::evaluation::TrajectoryRow;
use std::io::Write;
use std::path::Path;

/// Writes `rows` to `path`, one line per frame.
pub fn write(path: &Path, rows: &[TrajectoryRow]) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(
        out,
        "part,t_s,target_x_mm,target_y_mm,target_theta_rad,path_x_mm,path_y_mm,path_theta_rad,estimate_x_mm,estimate_y_mm,estimate_theta_rad,true_x_mm,true_y_mm,true_theta_rad,servo_saturations"
    )?;
    for r in rows {
        let e = r
            .estimate
            .map(|p| format!("{:.1},{:.1},{:.4}", p.x_mm, p.y_mm, p.theta_rad))
            .unwrap_or_else(|| ",,".into());
        writeln!(
            out,
            "{:?},{:.4},{:.1},{:.1},{:.4},{:.1},{:.1},{:.4},{e},{:.1},{:.1},{:.4},{}",
            r.part,
            r.t_s,
            r.target.x_mm,
            r.target.y_mm,
            r.target.theta_rad,
            r.on_path.x_mm,
            r.on_path.y_mm,
            r.on_path.theta_rad,
            r.truth.x_mm,
            r.truth.y_mm,
            r.truth.theta_rad,
            r.servo_saturations
        )?;
    }
    out.flush()?;
    Ok(())
}
