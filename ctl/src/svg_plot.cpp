// The SVG writer: coordinates with two decimals, text with XML escapes.
#include "svg_plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "format.hpp"

namespace zstar::ctl {

namespace {

constexpr double kCmPerM = 100.0;
constexpr double kMarginLeft = 64;
constexpr double kMarginRight = 24;
constexpr double kMarginTop = 40;
constexpr double kMarginBottom = 56;
constexpr double kLegendWidth = 190;
constexpr double kLegendRow = 18;

// tab10: distinguishable, and readable in grey print.
constexpr std::array<const char*, 10> kColours = {"#1f77b4",
                                                  "#ff7f0e",
                                                  "#2ca02c",
                                                  "#d62728",
                                                  "#9467bd",
                                                  "#8c564b",
                                                  "#e377c2",
                                                  "#7f7f7f",
                                                  "#bcbd22",
                                                  "#17becf"};

/// 1, 2 or 5 times a power of ten, the nearest at or above `raw`.
double nice_step(double raw) {
    if (!(raw > 0.0)) {
        return 1.0;
    }
    const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
    for (const double m : {1.0, 2.0, 5.0, 10.0}) {
        if (m * magnitude >= raw * (1.0 - 1e-9)) {
            return m * magnitude;
        }
    }
    return 10.0 * magnitude;
}

/// Decimals enough to print multiples of `step` exactly.
int decimals_for(double step) {
    return step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
}

std::string num(double v) {
    return fixed(v, 2);
}

}  // namespace

PlotStroke plot_stroke_from(const proto::Stroke& stroke) {
    PlotStroke p;
    p.sensor = stroke.sensor;
    p.stroke = stroke.stroke;
    p.distance_cm = stroke.distance * kCmPerM;
    if (stroke.path && !stroke.path->empty()) {
        const auto& first = stroke.path->front().p;
        p.xy_cm.reserve(stroke.path->size());
        for (const proto::PathPoint& pt : *stroke.path) {
            p.xy_cm.push_back({(pt.p[0] - first[0]) * kCmPerM, (pt.p[1] - first[1]) * kCmPerM});
        }
    } else {
        p.xy_cm.push_back({0.0, 0.0});
        p.xy_cm.push_back({stroke.displacement[0] * kCmPerM, stroke.displacement[1] * kCmPerM});
    }
    return p;
}

PlotLayout compute_layout(const std::vector<PlotStroke>& strokes, double plot_size_px) {
    double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
    for (const PlotStroke& s : strokes) {
        for (const auto& pt : s.xy_cm) {
            if (!std::isfinite(pt[0]) || !std::isfinite(pt[1])) {
                continue;
            }
            x_min = std::min(x_min, pt[0]);
            x_max = std::max(x_max, pt[0]);
            y_min = std::min(y_min, pt[1]);
            y_max = std::max(y_max, pt[1]);
        }
    }
    // Margin of 10 % of the larger extent, and each axis at least 1 cm, centred on its data.
    const double extent = std::max({x_max - x_min, y_max - y_min, 1.0});
    const double pad = 0.1 * extent;
    auto widen = [&](double& lo, double& hi) {
        lo -= pad;
        hi += pad;
        const double minimum = std::max(1.0, 0.25 * extent);
        if (hi - lo < minimum) {
            const double mid = 0.5 * (lo + hi);
            lo = mid - 0.5 * minimum;
            hi = mid + 0.5 * minimum;
        }
    };
    widen(x_min, x_max);
    widen(y_min, y_max);

    PlotLayout l;
    l.tick_cm = nice_step(std::max(x_max - x_min, y_max - y_min) / 6.0);
    // Snap the range outwards to whole ticks so that the frame starts and ends on a tick.
    l.x_min = std::floor(x_min / l.tick_cm) * l.tick_cm;
    l.x_max = std::ceil(x_max / l.tick_cm) * l.tick_cm;
    l.y_min = std::floor(y_min / l.tick_cm) * l.tick_cm;
    l.y_max = std::ceil(y_max / l.tick_cm) * l.tick_cm;
    l.px_per_cm = plot_size_px / std::max(l.x_max - l.x_min, l.y_max - l.y_min);
    l.plot_width = (l.x_max - l.x_min) * l.px_per_cm;
    l.plot_height = (l.y_max - l.y_min) * l.px_per_cm;
    l.plot_left = kMarginLeft;
    l.plot_top = kMarginTop;
    const double legend_height = kLegendRow * static_cast<double>(strokes.size() + 1) + kMarginTop;
    l.width = kMarginLeft + l.plot_width + kMarginRight + kLegendWidth;
    l.height = std::max(kMarginTop + l.plot_height + kMarginBottom, legend_height);
    // The scale bar: a 1/2/5 length near a fifth of the shown width.
    l.scale_bar_cm = nice_step((l.x_max - l.x_min) / 5.0);
    return l;
}

std::string xml_escape(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    for (const char c : text) {
        switch (c) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            case '\'':
                out += "&apos;";
                break;
            default:
                out += c;
        }
    }
    return out;
}

std::string render_svg(const std::vector<PlotStroke>& strokes,
                       const PlotLayout& l,
                       const std::string& title) {
    std::string s;
    s += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    s += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + num(l.width) + "\" height=\"" +
         num(l.height) + "\" viewBox=\"0 0 " + num(l.width) + " " + num(l.height) +
         "\" font-family=\"sans-serif\" font-size=\"12\">\n";
    s += "<title>" + xml_escape(title) + "</title>\n";
    s += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    s += "<text x=\"" + num(l.plot_left + 0.5 * l.plot_width) +
         "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">" + xml_escape(title) + "</text>\n";

    // Grid and ticks at multiples of tick_cm; labels with as many decimals as the step needs.
    const int dec = decimals_for(l.tick_cm);
    const double right = l.plot_left + l.plot_width;
    const double bottom = l.plot_top + l.plot_height;
    s += "<g id=\"grid\" stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
    std::string labels;
    const auto nx = static_cast<long>(std::llround((l.x_max - l.x_min) / l.tick_cm));
    for (long i = 0; i <= nx; ++i) {
        const double v = l.x_min + static_cast<double>(i) * l.tick_cm;
        const double x = l.px(v);
        s += "<line x1=\"" + num(x) + "\" y1=\"" + num(l.plot_top) + "\" x2=\"" + num(x) +
             "\" y2=\"" + num(bottom) + "\"/>\n";
        labels += "<line x1=\"" + num(x) + "\" y1=\"" + num(bottom) + "\" x2=\"" + num(x) +
                  "\" y2=\"" + num(bottom + 5) + "\" stroke=\"black\"/>\n";
        labels += "<text x=\"" + num(x) + "\" y=\"" + num(bottom + 18) +
                  "\" text-anchor=\"middle\">" + fixed(v, dec) + "</text>\n";
    }
    const auto ny = static_cast<long>(std::llround((l.y_max - l.y_min) / l.tick_cm));
    for (long i = 0; i <= ny; ++i) {
        const double v = l.y_min + static_cast<double>(i) * l.tick_cm;
        const double y = l.py(v);
        s += "<line x1=\"" + num(l.plot_left) + "\" y1=\"" + num(y) + "\" x2=\"" + num(right) +
             "\" y2=\"" + num(y) + "\"/>\n";
        labels += "<line x1=\"" + num(l.plot_left - 5) + "\" y1=\"" + num(y) + "\" x2=\"" +
                  num(l.plot_left) + "\" y2=\"" + num(y) + "\" stroke=\"black\"/>\n";
        labels += "<text x=\"" + num(l.plot_left - 8) + "\" y=\"" + num(y + 4) +
                  "\" text-anchor=\"end\">" + fixed(v, dec) + "</text>\n";
    }
    s += "</g>\n";
    s += "<g id=\"axes\">\n";
    s += "<rect x=\"" + num(l.plot_left) + "\" y=\"" + num(l.plot_top) + "\" width=\"" +
         num(l.plot_width) + "\" height=\"" + num(l.plot_height) +
         "\" fill=\"none\" stroke=\"black\"/>\n";
    s += labels;
    s += "<text x=\"" + num(l.plot_left + 0.5 * l.plot_width) + "\" y=\"" + num(bottom + 40) +
         "\" text-anchor=\"middle\">P<tspan baseline-shift=\"sub\" font-size=\"9\">x</tspan>"
         " (cm)</text>\n";
    s += "<text x=\"16\" y=\"" + num(l.plot_top + 0.5 * l.plot_height) +
         "\" text-anchor=\"middle\" transform=\"rotate(-90 16 " +
         num(l.plot_top + 0.5 * l.plot_height) +
         ")\">P<tspan baseline-shift=\"sub\" font-size=\"9\">y</tspan> (cm)</text>\n";
    s += "</g>\n";

    // Strokes, then their end points and the common origin on top.
    s += "<g id=\"strokes\" fill=\"none\" stroke-width=\"1.8\" stroke-linejoin=\"round\">\n";
    for (std::size_t i = 0; i < strokes.size(); ++i) {
        const PlotStroke& st = strokes[i];
        s += "<polyline class=\"stroke\" data-stroke=\"" + std::to_string(st.stroke) +
             "\" stroke=\"" + kColours[i % kColours.size()] + "\" points=\"";
        bool first = true;
        for (const auto& pt : st.xy_cm) {
            if (!std::isfinite(pt[0]) || !std::isfinite(pt[1])) {
                continue;
            }
            s += (first ? "" : " ") + num(l.px(pt[0])) + "," + num(l.py(pt[1]));
            first = false;
        }
        s += "\"/>\n";
    }
    s += "</g>\n";
    s += "<g id=\"end-points\">\n";
    for (std::size_t i = 0; i < strokes.size(); ++i) {
        if (strokes[i].xy_cm.empty()) {
            continue;
        }
        const auto& end = strokes[i].xy_cm.back();
        s += "<circle cx=\"" + num(l.px(end[0])) + "\" cy=\"" + num(l.py(end[1])) +
             "\" r=\"3\" fill=\"" + kColours[i % kColours.size()] + "\"/>\n";
    }
    s += "<circle id=\"origin\" cx=\"" + num(l.px(0)) + "\" cy=\"" + num(l.py(0)) +
         "\" r=\"3.5\" fill=\"black\"/>\n";
    s += "</g>\n";

    // Scale bar in the lower left corner of the plot area.
    const double bar_px = l.scale_bar_cm * l.px_per_cm;
    const double bx = l.plot_left + 12;
    const double by = bottom - 14;
    s += "<g id=\"scale-bar\" stroke=\"black\" stroke-width=\"2\">\n";
    s += "<line x1=\"" + num(bx) + "\" y1=\"" + num(by) + "\" x2=\"" + num(bx + bar_px) +
         "\" y2=\"" + num(by) + "\"/>\n";
    s += "<line x1=\"" + num(bx) + "\" y1=\"" + num(by - 4) + "\" x2=\"" + num(bx) + "\" y2=\"" +
         num(by + 4) + "\"/>\n";
    s += "<line x1=\"" + num(bx + bar_px) + "\" y1=\"" + num(by - 4) + "\" x2=\"" +
         num(bx + bar_px) + "\" y2=\"" + num(by + 4) + "\"/>\n";
    s += "<text x=\"" + num(bx + 0.5 * bar_px) + "\" y=\"" + num(by - 6) +
         "\" text-anchor=\"middle\" stroke=\"none\">" +
         fixed(l.scale_bar_cm, decimals_for(l.scale_bar_cm)) + " cm</text>\n";
    s += "</g>\n";

    // Legend to the right of the plot.
    const double lx = right + kMarginRight;
    s += "<g id=\"legend\">\n";
    for (std::size_t i = 0; i < strokes.size(); ++i) {
        const double y = l.plot_top + 10 + kLegendRow * static_cast<double>(i);
        s += "<line x1=\"" + num(lx) + "\" y1=\"" + num(y) + "\" x2=\"" + num(lx + 22) +
             "\" y2=\"" + num(y) + "\" stroke=\"" + kColours[i % kColours.size()] +
             "\" stroke-width=\"3\"/>\n";
        std::string label =
            (strokes[i].sensor != 0 ? "sensor " + std::to_string(strokes[i].sensor) + " "
                                    : std::string()) +
            "stroke " + std::to_string(strokes[i].stroke) + ": " +
            fixed(strokes[i].distance_cm, 2) + " cm";
        s += "<text x=\"" + num(lx + 28) + "\" y=\"" + num(y + 4) + "\">" + xml_escape(label) +
             "</text>\n";
    }
    s += "</g>\n";
    s += "</svg>\n";
    return s;
}

}  // namespace zstar::ctl
