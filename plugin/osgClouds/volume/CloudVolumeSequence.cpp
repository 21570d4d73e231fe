/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolumeSequence>

#include <osg/FrameStamp>
#include <osg/NodeVisitor>
#include <osg/Notify>

#include <algorithm>
#include <cmath>

namespace osgClouds
{

namespace
{
std::string mismatch(const CloudVolume& a, const CloudVolume& b)
{
    if (!a.getGrid().sameAs(b.getGrid()))
        return "the volumes' grids differ (" + std::to_string(a.getGrid().nx) + " x " +
               std::to_string(a.getGrid().ny) + " x " + std::to_string(a.getGrid().nz) + " against " +
               std::to_string(b.getGrid().nx) + " x " + std::to_string(b.getGrid().ny) + " x " +
               std::to_string(b.getGrid().nz) + ", or their spacing or levels)";
    if (!a.getLobes().sameAs(b.getLobes()))
        return "the volumes' phase lobes differ";
    return std::string();
}
} // namespace

osg::ref_ptr<CloudVolume> interpolateVolumes(const CloudVolume& a, const CloudVolume& b, double s,
                                             std::string& error)
{
    error = mismatch(a, b);
    if (error.empty() && !(s >= 0.0 && s <= 1.0))
        error = "interpolation fraction " + std::to_string(s) + " is not in [0, 1]";
    if (!error.empty())
        return nullptr;
    const std::size_t n = a.getGrid().voxelCount();
    const std::size_t lobes = std::size_t(a.getLobes().count);
    CloudVolume::Fields f;
    f.grid = a.getGrid();
    f.lobes = a.getLobes();
    f.geo = a.getGeoReference();
    f.extinction.resize(n);
    f.albedo.resize(n);
    f.phaseWeights.resize(n * lobes);
    const std::vector<float>&ea = a.getExtinction(), &eb = b.getExtinction();
    const std::vector<float>&aa = a.getAlbedo(), &ab = b.getAlbedo();
    const std::vector<float>&wa = a.getPhaseWeights(), &wb = b.getPhaseWeights();
    for (std::size_t c = 0; c < n; ++c)
    {
        const double sa = double(ea[c]) * aa[c], sb = double(eb[c]) * ab[c];
        const double e = (1.0 - s) * ea[c] + s * eb[c];
        const double scatter = (1.0 - s) * sa + s * sb;
        f.extinction[c] = float(e);
        f.albedo[c] = e > 0.0 ? float(std::min(1.0, scatter / e)) : float((1.0 - s) * aa[c] + s * ab[c]);
        double suma = 0.0, sumb = 0.0;
        for (std::size_t l = 0; l < lobes; ++l)
        {
            suma += std::max(0.0f, wa[c * lobes + l]);
            sumb += std::max(0.0f, wb[c * lobes + l]);
        }
        // A cell clear in both steps keeps the mean of the two steps' normalized weights.
        const double ka = suma > 0.0 ? (scatter > 0.0 ? (1.0 - s) * sa : 1.0 - s) / suma : 0.0;
        const double kb = sumb > 0.0 ? (scatter > 0.0 ? s * sb : s) / sumb : 0.0;
        for (std::size_t l = 0; l < lobes; ++l)
            f.phaseWeights[c * lobes + l] =
                float(ka * std::max(0.0f, wa[c * lobes + l]) + kb * std::max(0.0f, wb[c * lobes + l]));
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    if (!v)
        error = report.error;
    return v;
}

// ---------------------------------------------------------------------------------------------

CloudVolumeSequence::CloudVolumeSequence() {}

CloudVolumeSequence::CloudVolumeSequence(const CloudVolumeSequence& rhs, const osg::CopyOp& copyop)
    : osg::Object(rhs, copyop), _steps(rhs._steps), _times(rhs._times)
{
}

CloudVolumeSequence::~CloudVolumeSequence() {}

bool CloudVolumeSequence::addStep(double seconds, const CloudVolume* volume, std::string& error)
{
    error.clear();
    if (!volume)
        error = "CloudVolumeSequence: step " + std::to_string(_steps.size()) + " has no volume";
    else if (!std::isfinite(seconds) || (!_times.empty() && !(seconds > _times.back())))
        error = "CloudVolumeSequence: step " + std::to_string(_steps.size()) + " at " +
                std::to_string(seconds) + " s does not come after the step before";
    else if (!_steps.empty())
    {
        const std::string m = mismatch(*_steps.front(), *volume);
        if (!m.empty())
            error = "CloudVolumeSequence: step " + std::to_string(_steps.size()) + ": " + m;
    }
    if (!error.empty())
        return false;
    _steps.push_back(volume);
    _times.push_back(seconds);
    return true;
}

osg::ref_ptr<const CloudVolume> CloudVolumeSequence::atStep(double x) const
{
    if (_steps.empty())
        return nullptr;
    if (!(x > 0.0))
        return _steps.front();
    const double last = double(_steps.size() - 1);
    if (x >= last)
        return _steps.back();
    const std::size_t a = std::size_t(std::floor(x));
    const double s = x - double(a);
    if (s == 0.0)
        return _steps[a];
    std::string error;
    osg::ref_ptr<const CloudVolume> v = interpolateVolumes(*_steps[a], *_steps[a + 1], s, error);
    if (!v)
        OSG_WARN << "[osgClouds::CloudVolumeSequence] " << error << std::endl;
    return v;
}

double CloudVolumeSequence::stepAt(double seconds) const
{
    if (_times.size() < 2 || !(seconds > _times.front()))
        return 0.0;
    if (seconds >= _times.back())
        return double(_times.size() - 1);
    const std::size_t b =
        std::size_t(std::upper_bound(_times.begin(), _times.end(), seconds) - _times.begin());
    return double(b - 1) + (seconds - _times[b - 1]) / (_times[b] - _times[b - 1]);
}

osg::ref_ptr<const CloudVolume> CloudVolumeSequence::atTime(double seconds) const
{
    return atStep(stepAt(seconds));
}

// ---------------------------------------------------------------------------------------------

CloudWeatherCallback::CloudWeatherCallback() {}

CloudWeatherCallback::CloudWeatherCallback(const CloudVolumeSequence* sequence) : _sequence(sequence) {}

CloudWeatherCallback::CloudWeatherCallback(const CloudWeatherCallback& rhs, const osg::CopyOp& copyop)
    : osg::Object(rhs, copyop), osg::Callback(rhs, copyop), osg::NodeCallback(rhs, copyop),
      _sequence(rhs._sequence), _speed(rhs._speed), _start(rhs._start), _interval(rhs._interval)
{
}

CloudWeatherCallback::~CloudWeatherCallback() {}

void CloudWeatherCallback::operator()(osg::Node* node, osg::NodeVisitor* nv)
{
    CloudNode* clouds = dynamic_cast<CloudNode*>(node);
    if (clouds && _sequence.valid() && _sequence->getNumSteps() > 0)
    {
        const osg::FrameStamp* stamp = nv ? nv->getFrameStamp() : nullptr;
        const double now = stamp ? stamp->getSimulationTime() : 0.0;
        if (_t0 < 0.0)
            _t0 = now;
        const double span = _sequence->getTime(_sequence->getNumSteps() - 1) - _sequence->getTime(0);
        _weatherTime = std::min(span, std::max(0.0, _start + _speed * (now - _t0)));
        // Quantized to the interval so every frame in between shows the same volume; the ends
        // are always reached.
        double shown = _weatherTime;
        if (_interval > 0.0 && _weatherTime < span)
            shown = std::floor(_weatherTime / _interval) * _interval;
        if (shown != _shownTime)
        {
            osg::ref_ptr<const CloudVolume> v = _sequence->atTime(_sequence->getTime(0) + shown);
            if (v.valid())
            {
                clouds->setVolume(v.get());
                _shownTime = shown;
                ++_volumesShown;
            }
        }
    }
    traverse(node, nv);
}

} // namespace osgClouds
