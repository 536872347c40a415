// SVG figure of stroke trajectories in the style of the thesis's figures: P_x against P_y (cm),
// every stroke drawn from the origin, equal aspect, ticks, a scale bar and a legend. Plain
// string building, no dependencies.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "zstar/proto/messages.hpp"

namespace zstar::ctl {

/// One stroke to draw: its horizontal path in cm, relative to its first point.
struct PlotStroke {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double distance_cm = 0;
    std::vector<std::array<double, 2>> xy_cm;  ///< starts at {0, 0}
};

/// From a STROKE message: its path when present (made relative to the first point), otherwise
/// the straight segment from the origin to the displacement.
PlotStroke plot_stroke_from(const proto::Stroke& stroke);

/// Where data lands on the canvas (pixels, y down). Equal aspect: one scale for both axes.
struct PlotLayout {
    double width = 0, height = 0;        ///< canvas
    double plot_left = 0, plot_top = 0;  ///< plot area, pixels
    double plot_width = 0, plot_height = 0;
    double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  ///< data range shown, cm
    double px_per_cm = 0;
    double tick_cm = 1;       ///< spacing of the ticks on both axes
    double scale_bar_cm = 1;  ///< length of the scale bar

    [[nodiscard]] double px(double x_cm) const noexcept {
        return plot_left + (x_cm - x_min) * px_per_cm;
    }
    [[nodiscard]] double py(double y_cm) const noexcept {
        return plot_top + (y_max - y_cm) * px_per_cm;
    }
};

/// The layout for `strokes`: the range covers every point and the origin with a margin, at
/// least 1 cm on each axis; the longer side spans `plot_size_px` pixels.
PlotLayout compute_layout(const std::vector<PlotStroke>& strokes, double plot_size_px = 480);

/// The whole SVG document (UTF-8, ends with a newline). One <polyline class="stroke"> per
/// stroke, in order, with data-stroke="N"; the scale bar is <g id="scale-bar">; the legend
/// lists "stroke N: L cm" with N and L from each stroke. `title` is escaped.
std::string render_svg(const std::vector<PlotStroke>& strokes,
                       const PlotLayout& layout,
                       const std::string& title);

/// Escapes & < > " ' for XML text and attributes.
std::string xml_escape(const std::string& text);

}  // namespace zstar::ctl
