//! Tiles on disk: one pass over the input sorts every point into the files
//! of the tiles whose core or halo holds it, so that each tile is then read
//! from its own file instead of from another pass over a LAZ input (whose
//! decoding costs about 4 s per 10M points here).
//!
//! A record: input index (u64), x y z (f64), the sensor origin (3 × f64,
//! NaN where unknown), intensity (f32, NaN where none) and ring (u32,
//! u32::MAX where none); 64 bytes, little-endian.

use super::*;
use crate::cloud::Intensity;

const RECORD: usize = 64;

/// What the records do not repeat: the intensity's source and scale, and
/// whether the input has rings.
#[derive(Clone, Default)]
pub(super) struct TileMeta {
    pub intensity: Option<Intensity>,
    pub ring: bool,
}

/// One pass over the input, each point appended to the file of every tile
/// that reaches it.
pub(super) fn distribute(
    src: Source,
    tiles: &[Tile],
    paths: &[std::path::PathBuf],
    log: &mut Log,
) -> Result<TileMeta> {
    let mut files = paths
        .iter()
        .map(|p| {
            std::fs::File::create(p)
                .map(|f| BufWriter::with_capacity(1 << 20, f))
                .map_err(|e| Error::io(p, e))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut meta = TileMeta::default();
    let mut record = [0u8; RECORD];
    src.chunks(log, &mut |start, _, c| {
        if start == 0 {
            meta.intensity = c.intensity.as_ref().map(|i| i.clone_without_values());
            meta.ring = c.field(crate::cloud::names::RING).is_some();
        }
        let rings = c.field(crate::cloud::names::RING);
        for i in 0..c.len() {
            if !c.is_finite(i) {
                continue;
            }
            let (x, y) = (c.x[i], c.y[i]);
            encode(&c, i, start + i as u64, rings, &mut record);
            for (k, tile) in tiles.iter().enumerate() {
                if tile.in_reach(x, y) {
                    let path = &paths[k];
                    files[k]
                        .write_all(&record)
                        .map_err(|e| Error::io(path, e))?;
                }
            }
        }
        Ok(())
    })?;
    for (f, p) in files.iter_mut().zip(paths) {
        f.flush().map_err(|e| Error::io(p, e))?;
    }
    Ok(meta)
}

fn encode(
    c: &PointCloud,
    i: usize,
    index: u64,
    rings: Option<&crate::cloud::Field>,
    out: &mut [u8; RECORD],
) {
    let o = c.origin.of_point(i).unwrap_or([f64::NAN; 3]);
    let words = [c.x[i], c.y[i], c.z[i], o[0], o[1], o[2]];
    out[..8].copy_from_slice(&index.to_le_bytes());
    for (k, w) in words.iter().enumerate() {
        out[8 + 8 * k..16 + 8 * k].copy_from_slice(&w.to_le_bytes());
    }
    let v = c
        .intensity
        .as_ref()
        .and_then(|v| v.values.get(i).copied())
        .unwrap_or(f32::NAN);
    out[56..60].copy_from_slice(&v.to_le_bytes());
    let ring = rings.map_or(u32::MAX, |r| r.data.get_f64(i) as u32);
    out[60..64].copy_from_slice(&ring.to_le_bytes());
}

/// A tile's points from its file, in input order.
pub(super) fn load_tile(path: &Path, tile: &Tile, meta: &TileMeta) -> Result<TileCloud> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(tile_of_records(bytes.chunks_exact(RECORD), tile, meta))
}

/// A tile gathered again, with its wider halo, from the tiles' files
/// rather than from another pass over the input: each point is taken from
/// the file of the tile whose core holds it (so none twice, and a LAZ
/// input is not decoded again), and the whole put back in input order.
pub(super) fn gather_from_store(
    cores: &[[f64; 4]],
    stored: &[std::path::PathBuf],
    tile: &Tile,
    meta: &TileMeta,
) -> Result<TileCloud> {
    let mut kept: Vec<[u8; RECORD]> = Vec::new();
    for (core, path) in cores.iter().zip(stored) {
        let owner = Tile {
            core: *core,
            halo: 0.0,
        };
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut r = BufReader::with_capacity(1 << 20, file);
        let mut record = [0u8; RECORD];
        loop {
            match r.read_exact(&mut record) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
                Err(e) => return Err(Error::io(path, e)),
            }
            let (x, y) = (f64_at(&record, 0), f64_at(&record, 1));
            if owner.in_core(x, y) && tile.in_reach(x, y) {
                kept.push(record);
            }
        }
    }
    kept.sort_unstable_by_key(|r| index_of(r));
    Ok(tile_of_records(kept.iter().map(|r| &r[..]), tile, meta))
}

fn f64_at(r: &[u8], k: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&r[8 + 8 * k..16 + 8 * k]);
    f64::from_le_bytes(b)
}

fn index_of(r: &[u8]) -> u64 {
    let mut idx = [0u8; 8];
    idx.copy_from_slice(&r[..8]);
    u64::from_le_bytes(idx)
}

/// A tile's cloud from its records, in their order.
fn tile_of_records<'a>(
    records: impl ExactSizeIterator<Item = &'a [u8]>,
    tile: &Tile,
    meta: &TileMeta,
) -> TileCloud {
    let n = records.len();
    let mut t = TileCloud {
        cloud: PointCloud::default(),
        index: Vec::with_capacity(n),
        core: Vec::with_capacity(n),
    };
    let mut intensity = meta.intensity.clone();
    let (mut origins, mut scans, mut ring) = (Vec::new(), Vec::with_capacity(n), Vec::new());
    let u32_at = |r: &[u8], at: usize| u32::from_le_bytes([r[at], r[at + 1], r[at + 2], r[at + 3]]);
    for r in records {
        let (x, y, z) = (f64_at(r, 0), f64_at(r, 1), f64_at(r, 2));
        t.index.push(index_of(r));
        t.core.push(tile.in_core(x, y));
        t.cloud.x.push(x);
        t.cloud.y.push(y);
        t.cloud.z.push(z);
        let o = [f64_at(r, 3), f64_at(r, 4), f64_at(r, 5)];
        scans.push(if o[0].is_nan() {
            u32::MAX
        } else {
            origin_slot(&mut origins, o)
        });
        if let Some(v) = intensity.as_mut() {
            v.values.push(f32::from_bits(u32_at(r, 56)));
        }
        if meta.ring {
            ring.push(u32_at(r, 60));
        }
    }
    t.cloud.intensity = intensity;
    if meta.ring {
        t.cloud.set_field(
            crate::cloud::names::RING,
            crate::cloud::FieldData::U32(ring),
        );
    }
    t.cloud.origin = origin_of(origins, scans);
    t
}

/// Replaces a tile's file by `t` (after a wider halo was gathered), so a
/// later round reads the same points.
pub(super) fn save_tile(path: &Path, t: &TileCloud) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let rings = t.cloud.field(crate::cloud::names::RING);
    let mut record = [0u8; RECORD];
    for i in 0..t.index.len() {
        encode(&t.cloud, i, t.index[i], rings, &mut record);
        w.write_all(&record).map_err(|e| Error::io(path, e))?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}
