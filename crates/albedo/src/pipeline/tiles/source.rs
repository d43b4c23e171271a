//! The input of a tiled run: one file, or the LAS/LAZ tiles of one survey
//! read one after the other as one cloud.

use super::*;
use crate::io::ReadOptions;

/// One file of a tiled run's input, and how to read it.
#[derive(Clone, Debug)]
pub struct TileInput {
    pub path: std::path::PathBuf,
    pub read: ReadOptions,
}

/// The input of a tiled run: one file, or the tiles of one survey, read
/// one after the other as one cloud (point indices run on across them).
#[derive(Clone, Copy)]
pub(crate) struct Source<'a> {
    pub inputs: &'a [TileInput],
}

impl Source<'_> {
    /// The file that messages about the whole run name: the first input.
    pub fn name(&self) -> &Path {
        self.inputs
            .first()
            .map_or(Path::new("(no input)"), |i| i.path.as_path())
    }

    /// Every chunk of every input, in order, with the index of its first
    /// point (counted across the inputs) and the input it is from; a given
    /// trajectory applied (said in `log` for each input's first chunk).
    pub fn chunks(
        &self,
        log: &mut Log,
        f: &mut dyn FnMut(u64, usize, PointCloud) -> Result<()>,
    ) -> Result<Vec<String>> {
        let quiet = super::super::log::Quiet;
        let mut quiet = Log::new(&quiet);
        let (mut start, mut notes) = (0u64, Vec::new());
        for (k, input) in self.inputs.iter().enumerate() {
            let mut first = true;
            let (_, n) = crate::io::read_chunks(&input.path, &input.read, CHUNK, &mut |mut c| {
                match (&input.read.trajectory, first) {
                    (Some(tr), true) => {
                        super::super::trajectory::apply_given(&mut c, &input.path, tr, log)?
                    }
                    (Some(tr), false) => {
                        super::super::trajectory::apply_given(&mut c, &input.path, tr, &mut quiet)?
                    }
                    (None, _) => {}
                }
                first = false;
                let len = c.len() as u64;
                f(start, k, c)?;
                start += len;
                Ok(())
            })?;
            notes.extend(n);
        }
        Ok(notes)
    }
}
