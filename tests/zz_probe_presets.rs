#[test]
fn probe_presets() {
    for e in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/presets")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().map(|x| x == "toml").unwrap_or(false) {
            match roadrig::preset::load(&p, &Default::default()) {
                Ok(pr) => { let r = pr.road.build(pr.settings.speed_mps, pr.settings.speed_mps * pr.settings.duration_s + 10.0); println!("OK {} -> {:?}", p.display(), r.map(|r| r.label)); }
                Err(e) => println!("ERR {}: {e}", p.display()),
            }
        }
    }
    let p = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/invalid/unknown-road.toml"));
    println!("{:?}", roadrig::preset::load(p, &Default::default()).err().map(|e| e.to_string()));
    let ov = roadrig::preset::Overrides { road: Some("concat:segments=[{kind=\"flat\",length_m=200},{kind=\"iso\",class=\"D\",length_m=300}],right=indep".into()), ..Default::default() };
    let p = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml"));
    println!("{:?}", roadrig::preset::load(p, &ov).err().map(|e| e.to_string()));
    let ov = roadrig::preset::Overrides { road: Some("iso:class=C,seed=7,right=coherent".into()), ..Default::default() };
    println!("{:?}", roadrig::preset::load(p, &ov).map(|p| p.road.build(20.0, 100.0).unwrap().label));
}
