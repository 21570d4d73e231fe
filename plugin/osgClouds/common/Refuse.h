// A setter's guard (private to the in-tree libraries): a value whose validate() names a fault is
// refused with a warning that names it, and the setter keeps what it had.
#ifndef OSGCLOUDS_REFUSE_H
#define OSGCLOUDS_REFUSE_H

#include <osg/Notify>

#include <string>

namespace osgClouds
{

/** True when value.validate() is empty; otherwise warns "<prefix><what> refused, keeping the
 *  previous: <fault>" and returns false. */
template <class T> bool acceptedOrWarned(const T& value, const char* prefix, const char* what)
{
    const std::string error = value.validate();
    if (error.empty())
        return true;
    OSG_WARN << prefix << what << " refused, keeping the previous: " << error << std::endl;
    return false;
}

} // namespace osgClouds

#endif
