use super::*;

#[test]
fn intensity_restores_u16_values_exactly() {
    let raw = FieldData::U16(vec![0, 3, 4605, 65535]);
    let i = Intensity::from_raw("intensity", &raw);
    assert_eq!(i.kind, IntensityKind::U16);
    assert_eq!(i.to_raw(), raw);
    assert_eq!(i.values[3], 1.0);
}

#[test]
fn eight_bit_values_in_u16_use_an_8_bit_scale() {
    let raw = FieldData::U16(vec![0, 127, 254]);
    let i = Intensity::from_raw("intensity", &raw);
    assert_eq!(i.kind, IntensityKind::U8);
    assert!((i.values[2] - 254.0 / 255.0).abs() < 1e-7);
    assert_eq!(i.to_raw(), raw);
}

#[test]
fn select_intensity_swaps_channels_without_loss() {
    let mut c = PointCloud {
        x: vec![0.0, 1.0],
        y: vec![0.0, 1.0],
        z: vec![0.0, 1.0],
        ..Default::default()
    };
    c.intensity = Some(Intensity::from_raw(
        "signal",
        &FieldData::U16(vec![10, 4000]),
    ));
    c.set_field("reflectivity", FieldData::U16(vec![3, 200]));
    c.select_intensity("reflectivity").unwrap();
    assert_eq!(c.intensity.as_ref().unwrap().source_name, "reflectivity");
    assert_eq!(
        c.field("signal").unwrap().data,
        FieldData::U16(vec![10, 4000])
    );
    assert!(c.select_intensity("nope").is_err());
}
