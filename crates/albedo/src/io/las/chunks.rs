//! LAS/LAZ read and written chunk by chunk, for runs that do not hold the
//! whole file (`--max-memory`).

use super::*;

/// Reads a LAS or LAZ file `chunk` points at a time, each chunk a cloud
/// with every field (and the file's origins), for runs that do not hold
/// the whole file. Returns the reader's notes.
pub fn read_chunks(
    path: &Path,
    strict: bool,
    chunk: usize,
    f: &mut dyn FnMut(PointCloud) -> Result<()>,
) -> Result<Vec<String>> {
    let (mut reader, short, mut notes) = open_reader(path, strict)?;
    let header = reader.header().clone();
    let mut left = short.map_or(header.number_of_points(), |(_, held)| held);
    let format = *header.point_format();
    let descriptors = header
        .all_vlrs()
        .find(|v| v.user_id == EXTRA_BYTES_USER && v.record_id == EXTRA_BYTES_RECORD)
        .map(|v| parse_descriptors(&v.data))
        .unwrap_or_default();
    let t = header.transforms();
    while left > 0 {
        let want = left.min(chunk.max(1) as u64);
        let data = reader.read_points(want).map_err(|e| bad(path, e))?;
        if data.len() as u64 != want {
            return Err(Error::bad_input(
                path,
                format!("the data ends {} points early", left - data.len() as u64),
            ));
        }
        left -= want;
        let mut columns = LasColumns::new(format, &descriptors, data.len());
        for p in data.points() {
            columns.push(&p.map_err(|e| bad(path, e))?, &descriptors);
        }
        drop(data);
        let mut cloud = columns.into_cloud(&descriptors);
        cloud.coordinate_resolution = Some([t.x.scale, t.y.scale, t.z.scale]);
        cloud.coordinate_offset = Some([t.x.offset, t.y.offset, t.z.offset]);
        apply_albedo_vlr(&header, &mut cloud);
        f(cloud)?;
    }
    if format.has_waveform {
        notes.push(
            "waveform packet descriptors (point formats 4, 5, 9, 10) are not kept".to_string(),
        );
    }
    Ok(notes)
}

/// The number of points a LAS/LAZ header promises, without reading them.
pub fn point_count(path: &Path) -> Result<u64> {
    let (file, short) = open_checked(path)?;
    let reader = las::Reader::new(io::BufReader::new(file)).map_err(|e| bad(path, e))?;
    Ok(short.map_or(reader.header().number_of_points(), |(_, held)| held))
}

/// The x, y bounds the header states: `[x0, y0, x1, y1]` (what a tiled
/// survey's files are told apart by, without reading their points).
pub fn header_bounds(path: &Path) -> Result<[f64; 4]> {
    let (file, _) = open_checked(path)?;
    let reader = las::Reader::new(io::BufReader::new(file)).map_err(|e| bad(path, e))?;
    let b = reader.header().bounds();
    Ok([b.min.x, b.min.y, b.max.x, b.max.y])
}

/// A LAS/LAZ file written chunk by chunk (the out-of-core runs): the
/// layout is decided by the first chunk, and every chunk must carry the
/// same fields. The header's counts and bounds are set on `close`.
pub struct ChunkWriter {
    writer: las::Writer<io::BufWriter<std::fs::File>>,
    layout: PointLayout,
    lost: Vec<String>,
    invalid: usize,
    intensity: bool,
}

impl ChunkWriter {
    pub fn new(first: &PointCloud, compress: bool, file: std::fs::File) -> io::Result<Self> {
        let mut lost = Vec::new();
        let all_fields = crate::io::flat_fields(first, true);
        let extras = extras_of(&all_fields);
        let layout = PointLayout::of(first, &extras);
        let header = header_of(first, &layout, &extras, compress, &mut lost)?;
        let options = las::WriterOptions::default().with_laz_parallelism(las::LazParallelism::Yes);
        let writer =
            las::Writer::with_options(io::BufWriter::with_capacity(1 << 20, file), header, options)
                .map_err(to_las_err)?;
        Ok(ChunkWriter {
            writer,
            layout,
            lost,
            invalid: 0,
            intensity: first.intensity.is_some(),
        })
    }

    pub fn write(&mut self, cloud: &PointCloud) -> io::Result<()> {
        let all_fields = crate::io::flat_fields(cloud, true);
        let extras = extras_of(&all_fields);
        let width: usize = extras.iter().map(|(_, d)| d.scalar_type().size()).sum();
        if width != self.layout.extra_len {
            return Err(io::Error::other(
                "a chunk carries other fields than the first (internal error)",
            ));
        }
        for i in 0..cloud.len() {
            self.writer
                .write_point(point_of(cloud, i, &self.layout, &extras))
                .map_err(to_las_err)?;
        }
        self.invalid += (0..cloud.len()).filter(|&i| !cloud.is_finite(i)).count();
        Ok(())
    }

    /// Finishes the file; what could not be stored as it was.
    pub fn close(mut self) -> io::Result<Vec<String>> {
        self.writer.close().map_err(to_las_err)?;
        if self.invalid > 0 {
            self.lost.push(format!(
                "{} points with NaN or infinite coordinates (LAS cannot store them: written at the offset and flagged withheld)",
                self.invalid
            ));
        }
        if self.intensity && !self.layout.raw_counts {
            self.lost
                .push("intensity is stored as 16-bit integers (normalised value × 65535)".into());
        }
        Ok(self.lost)
    }
}
