//! A window's surface and swapchain, and presenting a rendered image in it.
//!
//! Frames are drawn offscreen by the same renderer as every headless command, then
//! [`Swapchain::stage`] copies the finished colour image into an acquired swapchain image (a
//! plain copy when the renderer drew in the swapchain's byte order, as the window has it do;
//! else a 1:1 nearest blit, which converts exactly between 8-bit UNORM formats) with the HUD
//! box over its corner, and [`Swapchain::show`] presents it. So what the window shows is, pixel
//! for pixel, what `render` writes, and a screenshot is a readback of the offscreen image.
//!
//! Ownership: a [`Swapchain`] owns the surface, the swapchain (`None` until the window first
//! has an area) and its per-image semaphores, the acquire semaphore, the HUD staging buffer and
//! a [`CommandRing`], through which it records and submits like every other GPU user (so fault
//! injection covers the window too). Every handle is made before the value that owns it, each
//! in its own owner that destroys it when dropped, so a failure part-way leaks nothing and no
//! handle is ever null. `Drop` waits for the device to go idle and destroys the swapchain;
//! the fields then go in order, the surface after the swapchain.
//!
//! Synchronisation: one image staged at a time. `stage` waits for its own previous copy (the
//! ring's fence) before reusing the command buffer, the acquire semaphore and the HUD buffer,
//! acquires, and submits the copy; `show` presents it and waits for the copy, so the caller
//! may resize or redraw the renderer's image once it returns (the renderer's first barrier on
//! its colour image also waits for transfers, which keeps synchronisation validation exact).
//! The "rendered" semaphore is per swapchain image, because the presentation engine may hold
//! it until that image comes round again.
//!
//! Resizing: lavapipe's X11 path reports a resize as `SUBOPTIMAL` from acquire, never
//! `OUT_OF_DATE`; both (and the window system's own resize event, through
//! [`Swapchain::recreate`]) rebuild the swapchain at the surface's current extent. A zero
//! extent (a minimised window) presents nothing until it grows again.

use std::sync::Arc;

use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};

use super::{Access, Buffer, BufferDesc, CommandRing, Context, Image};
use crate::{Error, Result};

/// How presents are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Wait for the display (FIFO).
    Vsync,
    /// As fast as the frames come (IMMEDIATE, else MAILBOX, else FIFO).
    Uncapped,
}

/// A box of pixels in the swapchain's byte order ([`Swapchain::is_bgra`]) copied over the
/// presented image (the HUD).
#[derive(Debug, Clone, Copy)]
pub struct HudBox<'a> {
    /// Tightly packed 4-byte pixels, top row first.
    pub pixels: &'a [u8],
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// What a present did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presented {
    /// The image is on screen.
    Shown,
    /// Nothing was shown: the window has no area, or the swapchain was out of date and has
    /// been rebuilt (draw again at the new size).
    Skipped,
    /// The window is gone (its surface was lost, as when the X window is destroyed under the
    /// viewer): nothing more can be shown.
    SurfaceLost,
}

/// A swapchain image filled by [`Swapchain::stage`] and not yet shown.
#[derive(Debug, Clone, Copy)]
struct Staged {
    /// Its index in the swapchain.
    index: u32,
    /// The acquire said the swapchain no longer matches the surface exactly.
    suboptimal: bool,
    /// The window's size when it was staged.
    size: [u32; 2],
}

/// A window surface with its swapchain.
pub struct Swapchain {
    images: Vec<vk::Image>,
    rendered: Vec<Semaphore>,
    /// `None` until the window first has an area.
    swapchain: Option<vk::SwapchainKHR>,
    extent: vk::Extent2D,
    format: vk::Format,
    present_mode: vk::PresentModeKHR,
    hud: Option<Buffer>,
    acquired: Semaphore,
    /// The image `stage` acquired and filled, waiting for `show`.
    staged: Option<Staged>,
    /// The copies into the swapchain images: the `gpu` layer's one submit path (its fence,
    /// and fault injection).
    commands: CommandRing,
    recreations: u32,
    swapchain_loader: ash::khr::swapchain::Device,
    surface: Surface,
    ctx: Arc<Context>,
}

/// A window's surface, destroyed when dropped (after the swapchain made on it).
struct Surface {
    raw: vk::SurfaceKHR,
    loader: ash::khr::surface::Instance,
}

impl Drop for Surface {
    fn drop(&mut self) {
        // SAFETY: the swapchain on it is destroyed first (`Swapchain::drop`), or none was made.
        unsafe { self.loader.destroy_surface(self.raw, None) };
    }
}

/// A binary semaphore, destroyed when dropped; its owner waits for the device first.
struct Semaphore {
    raw: vk::Semaphore,
    ctx: Arc<Context>,
}

impl Semaphore {
    fn new(ctx: &Arc<Context>) -> Result<Self> {
        // SAFETY: a valid create info on a live device.
        let raw = unsafe {
            ctx.device
                .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
        }
        .map_err(Error::vk("vkCreateSemaphore"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for Semaphore {
    fn drop(&mut self) {
        // SAFETY: no pending work uses it (the owner waited for the device).
        unsafe { self.ctx.device.destroy_semaphore(self.raw, None) };
    }
}

impl Swapchain {
    /// Creates a surface for the window and a swapchain at `size` (the surface's own extent
    /// wins where it has one). `sources` are the formats the caller can draw the images it
    /// stages in, in order of preference: the swapchain takes the first the window offers (so
    /// staging is a plain copy), else an 8-bit UNORM format it can blit `sources[0]` into. The
    /// context must have been opened with the window's instance extensions.
    pub fn new(
        ctx: &Arc<Context>,
        display: RawDisplayHandle,
        window: RawWindowHandle,
        size: [u32; 2],
        pacing: Pacing,
        sources: &[vk::Format],
    ) -> Result<Self> {
        // Made before the surface, so that a failure here leaves nothing to destroy.
        let commands = CommandRing::new(ctx)?;
        // SAFETY: the handles come from a live window that outlives this swapchain (the
        // window shell drops the swapchain first); the instance has the surface extensions.
        let surface =
            unsafe { ash_window::create_surface(&ctx.entry, &ctx.instance, display, window, None) }
                .map_err(Error::vk("vkCreate*SurfaceKHR"))?;
        let surface = Surface {
            raw: surface,
            loader: ash::khr::surface::Instance::new(&ctx.entry, &ctx.instance),
        };
        let swapchain_loader = ash::khr::swapchain::Device::new(&ctx.instance, &ctx.device);
        let (format, present_mode) = choose_format_and_mode(ctx, &surface, pacing, sources)?;
        let mut this = Self {
            images: Vec::new(),
            rendered: Vec::new(),
            swapchain: None,
            extent: vk::Extent2D::default(),
            format,
            present_mode,
            hud: None,
            acquired: Semaphore::new(ctx)?,
            staged: None,
            commands,
            recreations: 0,
            swapchain_loader,
            surface,
            ctx: ctx.clone(),
        };
        this.build(size)?;
        this.recreations = 0;
        Ok(this)
    }

    /// The swapchain's format and present mode, for the log.
    #[must_use]
    pub fn describe(&self) -> String {
        format!(
            "{:?} {:?}, {} images",
            self.format,
            self.present_mode,
            self.images.len()
        )
    }

    /// Whether the window's pixels are stored blue first (else red first).
    #[must_use]
    pub fn is_bgra(&self) -> bool {
        self.format == vk::Format::B8G8R8A8_UNORM
    }

    /// How often the swapchain was rebuilt after creation.
    #[must_use]
    pub fn recreations(&self) -> u32 {
        self.recreations
    }

    /// Rebuilds the swapchain at the surface's current extent (`size` where it has none); an
    /// image staged and not shown is dropped.
    pub fn recreate(&mut self, size: [u32; 2]) -> Result<()> {
        self.staged = None;
        self.wait()?;
        self.ctx.wait_idle()?;
        self.build(size)?;
        self.recreations += 1;
        Ok(())
    }

    /// Creates the swapchain (retiring the old one), its images' semaphores and the extent.
    fn build(&mut self, size: [u32; 2]) -> Result<()> {
        // SAFETY: a plain query on a live surface.
        let caps = unsafe {
            self.surface
                .loader
                .get_physical_device_surface_capabilities(
                    self.ctx.physical_device,
                    self.surface.raw,
                )
        }
        .map_err(Error::vk("vkGetPhysicalDeviceSurfaceCapabilitiesKHR"))?;
        let extent = if caps.current_extent.width == u32::MAX {
            vk::Extent2D {
                width: size[0].clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: size[1].clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        } else {
            caps.current_extent
        };
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(Error::Limit(
                "the window's swapchain images cannot be copied into (no TRANSFER_DST usage)"
                    .into(),
            ));
        }
        // The semaphores are idle: `recreate` waited for the device, and `new` made none yet.
        self.rendered.clear();
        self.images.clear();
        self.extent = extent;
        if extent.width == 0 || extent.height == 0 {
            // Minimised: keep the old swapchain retired until the window has area again.
            return Ok(());
        }
        let mut count = caps.min_image_count.max(2);
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        // Vulkan's "no old swapchain" is the null handle.
        let old = self.swapchain.unwrap_or_default();
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface.raw)
            .min_image_count(count)
            .image_format(self.format)
            .image_color_space(vk::ColorSpaceKHR::SRGB_NONLINEAR)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(self.present_mode)
            .clipped(true)
            .old_swapchain(old);
        // SAFETY: a valid create info; the old swapchain is idle (the device waited) and is
        // destroyed right after its successor exists.
        let images = unsafe {
            let swapchain = self
                .swapchain_loader
                .create_swapchain(&info, None)
                .map_err(Error::vk("vkCreateSwapchainKHR"))?;
            if let Some(old) = self.swapchain.replace(swapchain) {
                self.swapchain_loader.destroy_swapchain(old, None);
            }
            self.swapchain_loader
                .get_swapchain_images(swapchain)
                .map_err(Error::vk("vkGetSwapchainImagesKHR"))?
        };
        for _ in 0..images.len() {
            self.rendered.push(Semaphore::new(&self.ctx)?);
        }
        self.images = images;
        Ok(())
    }

    fn wait(&mut self) -> Result<()> {
        self.commands.wait()
    }

    /// Copies `source` (the renderer's finished single-sample colour image, last used as
    /// `source_access`) with `hud` over its top-left corner into a newly acquired swapchain
    /// image, to be shown by [`Swapchain::show`], which returns when the copy is done.
    /// Returns `Shown` when an image is staged (then call `show`), `Skipped` when there is
    /// nothing to show into, `SurfaceLost` when the window is gone.
    pub fn stage(
        &mut self,
        source: &Image,
        source_access: Access,
        hud: Option<HudBox>,
        size: [u32; 2],
    ) -> Result<Presented> {
        if self.extent.width == 0 || self.extent.height == 0 || self.images.is_empty() {
            // A minimised window: look again at the surface.
            self.recreate(size)?;
            if self.images.is_empty() {
                return Ok(Presented::Skipped);
            }
        }
        let Some(swapchain) = self.swapchain else {
            return Ok(Presented::Skipped);
        };
        self.wait()?;
        if let Some(hud) = hud {
            self.stage_hud(hud)?;
        }
        // SAFETY: the swapchain and semaphore are live; the semaphore is unsignalled (its last
        // wait completed with the fence above).
        let acquired = unsafe {
            self.swapchain_loader.acquire_next_image(
                swapchain,
                u64::MAX,
                self.acquired.raw,
                vk::Fence::null(),
            )
        };
        let (index, suboptimal) = match acquired {
            Ok(result) => result,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.recreate(size)?;
                return Ok(Presented::Skipped);
            }
            Err(vk::Result::ERROR_SURFACE_LOST_KHR) => return Ok(Presented::SurfaceLost),
            Err(e) => return Err(Error::vk("vkAcquireNextImageKHR")(e)),
        };
        let target = self.images[index as usize];
        let cmd = self.commands.begin()?;
        self.record(cmd, target, source, source_access, hud);
        let waits = [vk::SemaphoreSubmitInfo::default()
            .semaphore(self.acquired.raw)
            .stage_mask(vk::PipelineStageFlags2::ALL_TRANSFER)];
        let signals = [vk::SemaphoreSubmitInfo::default()
            .semaphore(self.rendered[index as usize].raw)
            .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)];
        self.commands.submit_with(&waits, &signals)?;
        self.staged = Some(Staged {
            index,
            suboptimal,
            size,
        });
        Ok(Presented::Shown)
    }

    /// Presents the image [`Swapchain::stage`] prepared, if any.
    pub fn show(&mut self) -> Result<Presented> {
        let Some(Staged {
            index,
            suboptimal,
            size,
        }) = self.staged.take()
        else {
            return Ok(Presented::Skipped);
        };
        let Some(swapchain) = self.swapchain else {
            return Ok(Presented::Skipped);
        };
        let swapchains = [swapchain];
        let indices = [index];
        let wait_rendered = [self.rendered[index as usize].raw];
        let present_info = vk::PresentInfoKHR::default()
            .wait_semaphores(&wait_rendered)
            .swapchains(&swapchains)
            .image_indices(&indices);
        let presented = {
            let queue = self.ctx.queue();
            // SAFETY: the queue is locked; the image was acquired and its copy submitted,
            // signalling the semaphore the present waits on.
            unsafe { self.swapchain_loader.queue_present(*queue, &present_info) }
        };
        // The copy out of the renderer's image is done before the caller may resize (destroy)
        // or redraw it. The present already waited for it, so this costs microseconds.
        self.wait()?;
        match presented {
            Ok(false) if !suboptimal => Ok(Presented::Shown),
            Ok(_) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.recreate(size)?;
                Ok(Presented::Shown)
            }
            Err(vk::Result::ERROR_SURFACE_LOST_KHR) => Ok(Presented::SurfaceLost),
            Err(e) => Err(Error::vk("vkQueuePresentKHR")(e)),
        }
    }

    fn stage_hud(&mut self, hud: HudBox) -> Result<()> {
        let bytes = hud.pixels.len() as u64;
        if self.hud.as_ref().is_none_or(|b| b.desc.size < bytes) {
            self.hud = Some(Buffer::new(
                &self.ctx,
                "HUD staging",
                BufferDesc::new_cpu_to_gpu(bytes.max(4), vk::BufferUsageFlags::TRANSFER_SRC),
            )?);
        }
        if let Some(buffer) = self.hud.as_mut() {
            buffer.write(0, hud.pixels)?;
        }
        Ok(())
    }

    /// Records into `cmd` (recording, from the command ring) the copy of `source` into
    /// `target` with the HUD box over it, and the transitions around it.
    fn record(
        &self,
        cmd: vk::CommandBuffer,
        target: vk::Image,
        source: &Image,
        source_access: Access,
        hud: Option<HudBox>,
    ) {
        let device = &self.ctx.device;
        let color = vk::ImageSubresourceRange {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: 1,
        };
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
        let src = source.desc.extent;
        let width = src.width.min(self.extent.width) as i32;
        let height = src.height.min(self.extent.height) as i32;
        let corners = [
            vk::Offset3D::default(),
            vk::Offset3D {
                x: width,
                y: height,
                z: 1,
            },
        ];
        let blit = [vk::ImageBlit::default()
            .src_subresource(layers)
            .src_offsets(corners)
            .dst_subresource(layers)
            .dst_offsets(corners)];
        super::sync::record(
            device,
            cmd,
            &[],
            &[
                super::sync::image_barrier(source.raw, color, source_access, Access::TransferRead),
                super::sync::image_barrier(target, color, Access::Acquired, Access::TransferWrite),
            ],
        );
        // SAFETY: both images are in the layouts the barriers above moved them to; the regions
        // lie inside both; a copy only between images of one format.
        unsafe {
            if source.desc.format == self.format {
                let copy = [vk::ImageCopy {
                    src_subresource: layers,
                    src_offset: vk::Offset3D::default(),
                    dst_subresource: layers,
                    dst_offset: vk::Offset3D::default(),
                    extent: vk::Extent3D {
                        width: width as u32,
                        height: height as u32,
                        depth: 1,
                    },
                }];
                device.cmd_copy_image(
                    cmd,
                    source.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &copy,
                );
            } else {
                device.cmd_blit_image(
                    cmd,
                    source.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &blit,
                    vk::Filter::NEAREST,
                );
            }
        }
        if let (Some(hud), Some(buffer)) = (hud, self.hud.as_ref()) {
            let hud_width = hud.width.min(self.extent.width);
            let hud_height = hud.height.min(self.extent.height);
            if hud_width > 0 && hud_height > 0 {
                // The blit and the copy write the same image: order them.
                super::sync::record(
                    device,
                    cmd,
                    &[],
                    &[super::sync::image_barrier(
                        target,
                        color,
                        Access::TransferWrite,
                        Access::TransferWrite,
                    )],
                );
                let region = [vk::BufferImageCopy {
                    buffer_offset: 0,
                    buffer_row_length: hud.width,
                    buffer_image_height: hud.height,
                    image_subresource: layers,
                    image_offset: vk::Offset3D::default(),
                    image_extent: vk::Extent3D {
                        width: hud_width,
                        height: hud_height,
                        depth: 1,
                    },
                }];
                // SAFETY: the buffer holds `hud.width * hud.height` pixels; the region is
                // clipped to the image.
                unsafe {
                    device.cmd_copy_buffer_to_image(
                        cmd,
                        buffer.raw,
                        target,
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        &region,
                    );
                }
            }
        }
        super::sync::record(
            device,
            cmd,
            &[],
            &[super::sync::image_barrier(
                target,
                color,
                Access::TransferWrite,
                Access::Present,
            )],
        );
    }
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        if self.wait().is_err() || self.ctx.wait_idle().is_err() {
            log::warn!("waiting for the device failed while closing the window");
        }
        // The device is idle: the per-image semaphores, then the swapchain, go before the
        // surface (a field, dropped after this).
        self.rendered.clear();
        if let Some(swapchain) = self.swapchain.take() {
            // SAFETY: made here; nothing uses it any more.
            unsafe { self.swapchain_loader.destroy_swapchain(swapchain, None) };
        }
        self.hud = None;
    }
}

/// The swapchain format (the first of `sources` the window offers, else an 8-bit UNORM one
/// `sources[0]` blits into) and the present mode `pacing` asks for, on `surface`.
fn choose_format_and_mode(
    ctx: &Context,
    surface: &Surface,
    pacing: Pacing,
    sources: &[vk::Format],
) -> Result<(vk::Format, vk::PresentModeKHR)> {
    let physical = ctx.physical_device;
    // SAFETY: plain queries on a live surface of this instance.
    let (supported, formats, modes) = unsafe {
        (
            surface
                .loader
                .get_physical_device_surface_support(physical, ctx.queue_family, surface.raw)
                .map_err(Error::vk("vkGetPhysicalDeviceSurfaceSupportKHR"))?,
            surface
                .loader
                .get_physical_device_surface_formats(physical, surface.raw)
                .map_err(Error::vk("vkGetPhysicalDeviceSurfaceFormatsKHR"))?,
            surface
                .loader
                .get_physical_device_surface_present_modes(physical, surface.raw)
                .map_err(Error::vk("vkGetPhysicalDeviceSurfacePresentModesKHR"))?,
        )
    };
    if !supported {
        return Err(Error::Limit(format!(
            "{} cannot present to this window from its queue",
            ctx.info.name
        )));
    }
    let offered = |f: &vk::Format| formats.iter().any(|s| s.format == *f);
    if let Some(&format) = sources.iter().find(|f| offered(f)) {
        // The caller draws in this format: staging copies, no blit to check.
        return Ok((format, present_mode(pacing, &modes)));
    }
    let source = *sources
        .first()
        .ok_or_else(|| Error::Invalid("a swapchain needs a source format".into()))?;
    // UNORM, not sRGB: the window shows the bytes a PNG of the same frame holds.
    let format = [vk::Format::B8G8R8A8_UNORM, vk::Format::R8G8B8A8_UNORM]
        .into_iter()
        .find(|f| offered(f))
        .ok_or_else(|| {
            Error::Limit(format!(
                "the window offers no 8-bit UNORM BGRA or RGBA format (it offers {:?}); on Xvfb use a depth-24 screen (-screen 0 1024x768x24)",
                formats.iter().map(|f| f.format).collect::<Vec<_>>()
            ))
        })?;
    let blit_dst = ctx.format_features(format);
    let blit_src = ctx.format_features(source);
    if !blit_dst.contains(vk::FormatFeatureFlags::BLIT_DST)
        || !blit_src.contains(vk::FormatFeatureFlags::BLIT_SRC)
    {
        return Err(Error::Limit(format!(
            "{} cannot blit {source:?} into the window's {format:?}",
            ctx.info.name,
        )));
    }
    Ok((format, present_mode(pacing, &modes)))
}

/// The present mode `pacing` asks for among `modes` (FIFO, always supported, otherwise).
fn present_mode(pacing: Pacing, modes: &[vk::PresentModeKHR]) -> vk::PresentModeKHR {
    let preference: &[vk::PresentModeKHR] = match pacing {
        Pacing::Vsync => &[vk::PresentModeKHR::FIFO],
        Pacing::Uncapped => &[
            vk::PresentModeKHR::MAILBOX,
            vk::PresentModeKHR::IMMEDIATE,
            vk::PresentModeKHR::FIFO,
        ],
    };
    preference
        .iter()
        .copied()
        .find(|m| modes.contains(m))
        .unwrap_or(vk::PresentModeKHR::FIFO)
}
