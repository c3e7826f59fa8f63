//! Where a frame draws. [`RenderTarget`] is what the frame loop needs of any target: this
//! frame's attachments and what to record after the passes. [`OffscreenTarget`] is one: a
//! colour image (multisampled, with a single-sample resolve when `samples > 1`), a depth image
//! and a host-visible readback buffer; a window's swapchain image is the next.
//!
//! Colour is `R8G8B8A8_UNORM`, not sRGB: the demo wrote its material and shade values straight
//! to an 8-bit framebuffer (0.9 x yellow = 230), and an sRGB target would re-encode 0.5 as 188
//! and wash out the toon bands. Values reach the PNG exactly as the shaders compute them.
//!
//! The readback buffer's rows are padded to the device's `optimalBufferCopyRowPitchAlignment`;
//! [`OffscreenTarget::read_pixels`] strips that pitch row by row.

use std::sync::Arc;

use ash::vk;

use super::Readback;
use crate::gpu::{self, Access, Buffer, BufferDesc, Context, Image, ImageDesc};
use crate::{Error, Result};

/// The offscreen colour format (see the module docs).
pub const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
/// The same values stored blue first, as window systems want them: a window's frames are
/// drawn in it so that presenting is a plain copy (lavapipe's format-converting blit costs
/// as much as the present itself). Read back, its pixels are swapped into RGBA order.
pub const BLUE_FIRST_FORMAT: vk::Format = vk::Format::B8G8R8A8_UNORM;
const BYTES_PER_PIXEL: u64 = 4;
/// The largest image crusher will allocate for readback, whatever the device allows.
const MAX_READBACK_BYTES: u64 = 1 << 30;

/// Size and sample count of a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TargetDesc {
    /// Pixels across.
    pub width: u32,
    /// Pixels down.
    pub height: u32,
    /// Samples per pixel (1, 2, 4 or 8).
    pub samples: u32,
}

/// What the frame loop needs of wherever it draws. The attachments start each frame in an
/// undefined layout (their contents are cleared); after the passes, colour images are in
/// `COLOR_ATTACHMENT_OPTIMAL` until [`RenderTarget::record_after_passes`] moves them on.
pub trait RenderTarget {
    /// Size in pixels.
    fn extent(&self) -> vk::Extent2D;
    /// The colour image the passes draw into (multisampled when `samples > 1`).
    fn draw_attachment(&self) -> &Image;
    /// The single-sample image a multisampled draw resolves into.
    fn resolve_attachment(&self) -> Option<&Image>;
    /// The depth image.
    fn depth_attachment(&self) -> &Image;
    /// Records what follows the passes on `cmd` (the offscreen target copies its colour into
    /// the readback buffer when `readback`; a swapchain image would move to presentation).
    fn record_after_passes(&self, device: &ash::Device, cmd: vk::CommandBuffer, readback: Readback);
}

/// Colour, depth and readback storage for rendering at one size.
pub struct OffscreenTarget {
    /// Size and samples.
    pub desc: TargetDesc,
    /// The colour format: [`COLOR_FORMAT`] or [`BLUE_FIRST_FORMAT`].
    pub color_format: vk::Format,
    /// The depth format the device renders to.
    pub depth_format: vk::Format,
    /// The multisampled colour image when `samples > 1`.
    pub color_msaa: Option<Image>,
    /// The single-sample colour image that is read back.
    pub color: Image,
    /// The depth image (multisampled like the colour).
    pub depth: Image,
    /// Host-visible rows of the resolved colour.
    pub readback: Buffer,
    /// Bytes per row in `readback`.
    pub row_pitch: u64,
}

impl OffscreenTarget {
    /// Checks `desc` against the device limits, then creates the images and buffer, in
    /// [`COLOR_FORMAT`].
    pub fn new(ctx: &Arc<Context>, desc: TargetDesc) -> Result<Self> {
        Self::with_format(ctx, desc, COLOR_FORMAT)
    }

    /// As [`OffscreenTarget::new`], in `color_format` ([`COLOR_FORMAT`] or
    /// [`BLUE_FIRST_FORMAT`]).
    pub fn with_format(
        ctx: &Arc<Context>,
        desc: TargetDesc,
        color_format: vk::Format,
    ) -> Result<Self> {
        if ![COLOR_FORMAT, BLUE_FIRST_FORMAT].contains(&color_format) {
            return Err(Error::Invalid(format!(
                "colour format {color_format:?}: use {COLOR_FORMAT:?} or {BLUE_FIRST_FORMAT:?}"
            )));
        }
        let limits = &ctx.info.limits;
        check_size(desc, limits.max_image_dimension_2d)?;
        let samples = sample_flag(desc.samples)?;
        let depth_format = pick_depth_format(ctx)?;
        if !limits.color_sample_counts.contains(samples)
            || !limits.depth_sample_counts.contains(samples)
        {
            return Err(Error::Limit(format!(
                "{} samples per pixel are not supported by {} (colour {:?}, depth {:?})",
                desc.samples, ctx.info.name, limits.color_sample_counts, limits.depth_sample_counts
            )));
        }
        let alignment = limits
            .optimal_buffer_copy_row_pitch_alignment
            .max(BYTES_PER_PIXEL);
        let row_pitch = (desc.width as u64 * BYTES_PER_PIXEL).div_ceil(alignment) * alignment;
        let readback_bytes = row_pitch * desc.height as u64;
        if readback_bytes > MAX_READBACK_BYTES {
            return Err(Error::Limit(format!(
                "a {}x{} image needs {} MiB for readback, more than crusher's {} MiB limit",
                desc.width,
                desc.height,
                readback_bytes >> 20,
                MAX_READBACK_BYTES >> 20
            )));
        }

        let color_msaa = if desc.samples > 1 {
            Some(Image::new(
                ctx,
                "colour (multisampled)",
                ImageDesc::new_2d(
                    desc.width,
                    desc.height,
                    color_format,
                    vk::ImageUsageFlags::COLOR_ATTACHMENT
                        | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
                    vk::ImageAspectFlags::COLOR,
                )
                .with_samples(samples),
            )?)
        } else {
            None
        };
        let color = Image::new(
            ctx,
            "colour",
            ImageDesc::new_2d(
                desc.width,
                desc.height,
                color_format,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
                vk::ImageAspectFlags::COLOR,
            ),
        )?;
        let depth = Image::new(
            ctx,
            "depth",
            ImageDesc::new_2d(
                desc.width,
                desc.height,
                depth_format,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                vk::ImageAspectFlags::DEPTH,
            )
            .with_samples(samples),
        )?;
        let readback = Buffer::new(
            ctx,
            "readback",
            BufferDesc::new_gpu_to_cpu(readback_bytes, vk::BufferUsageFlags::TRANSFER_DST),
        )?;
        Ok(Self {
            desc,
            color_format,
            depth_format,
            color_msaa,
            color,
            depth,
            readback,
            row_pitch,
        })
    }

    /// The image the passes draw into.
    #[must_use]
    pub fn draw_image(&self) -> &Image {
        self.color_msaa.as_ref().unwrap_or(&self.color)
    }

    /// The copy region that writes `color` into `readback` with the padded pitch.
    pub fn readback_region(&self) -> vk::BufferImageCopy {
        vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: (self.row_pitch / BYTES_PER_PIXEL) as u32,
            buffer_image_height: self.desc.height,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: self.desc.width,
                height: self.desc.height,
                depth: 1,
            },
        }
    }

    /// The read-back pixels as tightly packed RGBA rows, top row first (whatever the format).
    pub fn read_pixels(&self) -> Result<Vec<u8>> {
        let mapped = self.readback.mapped()?;
        let row_bytes = (self.desc.width as u64 * BYTES_PER_PIXEL) as usize;
        let mut pixels = Vec::with_capacity(row_bytes * self.desc.height as usize);
        for row in mapped
            .chunks(self.row_pitch as usize)
            .take(self.desc.height as usize)
        {
            pixels.extend_from_slice(&row[..row_bytes]);
        }
        if self.color_format == BLUE_FIRST_FORMAT {
            for pixel in pixels.chunks_exact_mut(4) {
                pixel.swap(0, 2);
            }
        }
        Ok(pixels)
    }
}

impl RenderTarget for OffscreenTarget {
    fn extent(&self) -> vk::Extent2D {
        vk::Extent2D {
            width: self.desc.width,
            height: self.desc.height,
        }
    }

    fn draw_attachment(&self) -> &Image {
        self.draw_image()
    }

    fn resolve_attachment(&self) -> Option<&Image> {
        self.color_msaa.as_ref().map(|_| &self.color)
    }

    fn depth_attachment(&self) -> &Image {
        &self.depth
    }

    fn record_after_passes(
        &self,
        device: &ash::Device,
        cmd: vk::CommandBuffer,
        readback: Readback,
    ) {
        if readback == Readback::Skip {
            return;
        }
        let color = &self.color;
        gpu::sync::record(
            device,
            cmd,
            &[],
            &[gpu::sync::image_barrier(
                color.raw,
                color.desc.full_range(),
                Access::ColorAttachmentWrite,
                Access::TransferRead,
            )],
        );
        let region = [self.readback_region()];
        // SAFETY: recording; the image is in TRANSFER_SRC layout and the buffer is large enough.
        unsafe {
            device.cmd_copy_image_to_buffer(
                cmd,
                color.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                self.readback.raw,
                &region,
            )
        };
    }
}

fn check_size(desc: TargetDesc, max_dimension: u32) -> Result<()> {
    if desc.width == 0 || desc.height == 0 {
        return Err(Error::Invalid(format!(
            "image size {}x{} is empty: both sides must be at least 1",
            desc.width, desc.height
        )));
    }
    if desc.width > max_dimension || desc.height > max_dimension {
        return Err(Error::Limit(format!(
            "image size {}x{} exceeds the device's maxImageDimension2D of {max_dimension}",
            desc.width, desc.height
        )));
    }
    Ok(())
}

fn sample_flag(samples: u32) -> Result<vk::SampleCountFlags> {
    Ok(match samples {
        1 => vk::SampleCountFlags::TYPE_1,
        2 => vk::SampleCountFlags::TYPE_2,
        4 => vk::SampleCountFlags::TYPE_4,
        8 => vk::SampleCountFlags::TYPE_8,
        other => {
            return Err(Error::Invalid(format!(
                "{other} samples per pixel: use 1, 2, 4 or 8"
            )));
        }
    })
}

/// The first depth format the device can render to, in order of precision.
fn pick_depth_format(ctx: &Context) -> Result<vk::Format> {
    let candidates = [
        vk::Format::D32_SFLOAT,
        vk::Format::X8_D24_UNORM_PACK32,
        vk::Format::D16_UNORM,
    ];
    candidates
        .into_iter()
        .find(|&format| {
            ctx.format_features(format)
                .contains(vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT)
        })
        .ok_or_else(|| {
            Error::Limit(format!(
                "{} supports no depth attachment format",
                ctx.info.name
            ))
        })
}
