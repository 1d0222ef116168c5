//! Random streams and normal draws: one ChaCha8 stream per sample, read a buffer at a
//! time, and `StandardNormal`'s ziggurat fast path for a group of samples side by side.

use rand::{Rng, SeedableRng, TryRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Sample `s`'s random stream: ChaCha8 (`seed`, stream `s`) read a buffer of 32 words at
/// a time. The `u64`s come out exactly as `ChaCha8Rng::next_u64` gives them (two
/// consecutive 32-bit words, little-endian, which is what `fill_bytes` writes), but a
/// draw is a load and an increment instead of the block RNG's bookkeeping. (`next_u32`
/// takes the low half of the next `u64`; nothing here draws one.)
pub(super) struct Stream {
    rng: ChaCha8Rng,
    buf: [u8; 8 * STREAM_WORDS],
    pos: usize,
}

const STREAM_WORDS: usize = 32;

impl Stream {
    pub(super) fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Stream { rng, buf: [0; 8 * STREAM_WORDS], pos: STREAM_WORDS }
    }

    #[inline(never)]
    fn refill(&mut self) {
        self.rng.fill_bytes(&mut self.buf);
        self.pos = 0;
    }

    #[inline(always)]
    pub(super) fn next(&mut self) -> u64 {
        if self.pos >= STREAM_WORDS {
            self.refill();
        }
        let v = u64::from_le_bytes(self.buf.as_chunks::<8>().0[self.pos]);
        self.pos += 1;
        v
    }
}

/// A stream with words already read put back in front: a lane that misses the fast path
/// draws its normals through `StandardNormal` from the same words.
pub(super) struct Replay<'a> {
    pub(super) words: [u64; 2],
    pub(super) used: usize,
    pub(super) rng: &'a mut Stream,
}

impl TryRng for Replay<'_> {
    type Error = std::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.try_next_u64()? as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(match self.words.get(self.used) {
            Some(&w) => {
                self.used += 1;
                w
            }
            None => self.rng.next(),
        })
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            chunk.copy_from_slice(&self.try_next_u64()?.to_le_bytes()[..chunk.len()]);
        }
        Ok(())
    }
}

/// `rand_distr`'s `StandardNormal` is a 256-layer ziggurat: a word `w` gives the layer
/// `i = w & 0xff` and `u = 2 (1 + (w >> 12) / 2^52) - 3` in `[-1, 1)`, and
/// `x = u X[i]` is returned at once when `|x| < X[i + 1]` (about 99 % of draws). That
/// fast path is written out below for a whole group of samples at a time; any lane that
/// misses it gives its words back and draws through `StandardNormal` itself, so every
/// value is `StandardNormal`'s. The table `X` is `rand_distr`'s, read off
/// `StandardNormal` (its tables are private): a word with layer `i` and `u = 2^-10`
/// takes the fast path and returns `2^-10 X[i]` exactly. Entries not read that way are
/// `NaN`, which fails the fast-path test: layer 255 (whose test always fails) and 254
/// (whose bound is `X[255]`) always take the full path, about 0.4 % of normals. The
/// table is then checked on 4096 words against `StandardNormal` itself; should a
/// future `rand_distr` draw differently, the check fails, the table is all `NaN`, and
/// every normal takes the full path.
pub(super) fn ziggurat_layers() -> &'static [f64; 257] {
    static LAYERS: std::sync::OnceLock<[f64; 257]> = std::sync::OnceLock::new();
    LAYERS.get_or_init(|| {
        /// `(w >> 12)` for `u = 2^-10`: `2 (1 + 2^-1 + 2^-11) - 3`.
        const HALF_AND_A_BIT: u64 = (1 << 51) | (1 << 41);
        struct Probe(u64, u32);
        impl TryRng for Probe {
            type Error = std::convert::Infallible;
            fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
                Ok(self.try_next_u64()? as u32)
            }
            fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
                self.1 += 1;
                // After the first word (a missed fast path), words the fast path takes.
                Ok(if self.1 == 1 { self.0 } else { (HALF_AND_A_BIT << 12) | 1 })
            }
            fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
                dst.fill(0);
                Ok(())
            }
        }
        let mut layers = [f64::NAN; 257];
        for (i, x) in layers.iter_mut().enumerate().take(255) {
            let mut probe = Probe((HALF_AND_A_BIT << 12) | i as u64, 0);
            let v: f64 = StandardNormal.sample(&mut probe);
            if probe.1 == 1 {
                *x = v * 1024.0;
            }
        }
        let mut words = Stream::new(0, 0);
        let agrees = (0..4096).all(|_| {
            let w = words.next();
            let (x, fast) = fast_normal(&layers, w);
            let mut probe = Probe(w, 0);
            let v: f64 = StandardNormal.sample(&mut probe);
            !fast || (probe.1 == 1 && v.to_bits() == x.to_bits())
        });
        if agrees { layers } else { [f64::NAN; 257] }
    })
}

/// The ziggurat's first test on word `w` (see [`ziggurat_layers`]): the value, and
/// whether it is `StandardNormal`'s draw from `w`.
#[inline(always)]
pub(super) fn fast_normal(layers: &[f64; 257], w: u64) -> (f64, bool) {
    let i = (w & 0xff) as usize;
    let x = (f64::from_bits((w >> 12) | EXPONENT_ONE) - 3.0) * layers[i];
    (x, x.abs() < layers[i + 1])
}

/// `f64::from_bits(EXPONENT_ONE | m)` is `2 (1 + m / 2^52)`.
const EXPONENT_ONE: u64 = 1024 << 52;

impl TryRng for Stream {
    type Error = std::convert::Infallible;

    #[inline(always)]
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.next() as u32)
    }

    #[inline(always)]
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(self.next())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            chunk.copy_from_slice(&self.next().to_le_bytes()[..chunk.len()]);
        }
        Ok(())
    }
}
