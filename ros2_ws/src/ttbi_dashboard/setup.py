from setuptools import find_packages, setup

package_name = 'ttbi_dashboard'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The web page (HTML, JS, CSS, icon) is package data: it installs beside the modules and
    # the node serves it from there; nothing is fetched from the internet at run time.
    package_data={package_name: ['www/*']},
    include_package_data=True,
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='TTBI developers',
    maintainer_email='ttbi-dev@example.com',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'dashboard_node = ttbi_dashboard.dashboard_node:main',
    ]},
)
