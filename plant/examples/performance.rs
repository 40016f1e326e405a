//! Full-accelerator performance of the plant: 0-100 km/h time and top speed.
//!
//!     cargo run --release -p plant --example performance [-- key=value ...]
//!
//! Any `[vehicle]` parameter can be overridden, e.g. `gear_ratio=9.32` or `top_speed_kph=300`.

use plant::{InitialState, PlantInput, Vehicle, VehicleParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut table = toml::Table::new();
    for arg in std::env::args().skip(1) {
        let (k, v) = arg.split_once('=').ok_or("expected key=value")?;
        table.insert(k.to_string(), toml::Value::Float(v.parse()?));
    }
    let params: VehicleParams = toml::Value::Table(table).try_into()?;
    let h = 0.001;
    let mut car = Vehicle::new(params, InitialState::default(), h)?;
    let full = PlantInput {
        u_pct: 100.0,
        ..Default::default()
    };
    let (mut t_100, mut t_60) = (None, None);
    let mut v_prev = 0.0;
    let mut steady_since = 0.0;
    let mut t = 0.0;
    while t < 600.0 {
        let y = car.step(&full, 0.01)?;
        t = y.t_s;
        if t_60.is_none() && y.v_mps >= 60.0 / 3.6 {
            t_60 = Some(t);
        }
        if t_100.is_none() && y.v_mps >= 100.0 / 3.6 {
            t_100 = Some(t);
        }
        if (y.v_mps - v_prev).abs() < 1e-6 {
            steady_since += 0.01;
            if steady_since > 5.0 {
                break;
            }
        } else {
            steady_since = 0.0;
        }
        v_prev = y.v_mps;
    }
    let y = car.output();
    let fmt = |x: Option<f64>| x.map_or("not reached".into(), |t| format!("{t:.2} s"));
    println!("0-60 km/h:  {}", fmt(t_60));
    println!("0-100 km/h: {}", fmt(t_100));
    println!(
        "top speed:  {:.1} km/h ({:.2} m/s) after {:.0} s, motor {:.1} Nm, battery {:.1} A at {:.1} V",
        y.v_mps * 3.6,
        y.v_mps,
        y.t_s,
        y.motor_torque_nm,
        y.battery_current_a,
        y.battery_voltage_v
    );
    Ok(())
}
